//! Two bodies that touched, as the plant names them (URDF links, obstacles, parts): the key
//! the run log counts contacts by, and what a scenario's `expected_contact` names.

use std::fmt;

use serde::{Deserialize, Serialize};

/// A pair of bodies; written `"a / b"` in scenarios, notes and reports.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct ContactPair {
    /// The first body, as the plant reported it.
    pub a: String,
    /// The second body.
    pub b: String,
}

impl ContactPair {
    /// The pair of `a` and `b`, in that order.
    pub fn new(a: &str, b: &str) -> Self {
        ContactPair {
            a: a.to_string(),
            b: b.to_string(),
        }
    }

    /// Whether `other` names the same two bodies, in either order.
    pub fn same_bodies(&self, other: &ContactPair) -> bool {
        (self.a == other.a && self.b == other.b) || (self.a == other.b && self.b == other.a)
    }
}

impl fmt::Display for ContactPair {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} / {}", self.a, self.b)
    }
}

impl TryFrom<String> for ContactPair {
    type Error = String;

    fn try_from(text: String) -> Result<Self, String> {
        let mut names = text.split('/').map(str::trim);
        match (names.next(), names.next(), names.next()) {
            (Some(a), Some(b), None) if !a.is_empty() && !b.is_empty() => {
                Ok(ContactPair::new(a, b))
            }
            _ => Err(format!(
                "\"{text}\" is not a pair of bodies: write \"body / body\""
            )),
        }
    }
}

impl From<ContactPair> for String {
    fn from(pair: ContactPair) -> String {
        pair.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pair_reads_back_as_written_and_matches_in_either_order() {
        let p = ContactPair::try_from("finger_left / table".to_string()).unwrap();
        assert_eq!(p, ContactPair::new("finger_left", "table"));
        assert_eq!(p.to_string(), "finger_left / table");
        assert!(p.same_bodies(&ContactPair::new("table", "finger_left")));
        assert!(!p.same_bodies(&ContactPair::new("finger_right", "table")));
        assert!(!p.same_bodies(&ContactPair::new("table", "table")));
    }

    #[test]
    fn text_that_is_not_two_bodies_is_refused() {
        for bad in ["table", "a / b / c", " / table", "finger_left /"] {
            let e = ContactPair::try_from(bad.to_string()).unwrap_err();
            assert!(e.contains(bad) && e.contains("body / body"), "{e}");
        }
    }
}
