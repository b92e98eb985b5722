//! The samples of a study: grid points times random draws, each with its own seed.
//!
//! Sample `k` of a study with grid points `G` (the Cartesian product of the grids, the
//! first grid parameter varying slowest) and `D` draws per point is grid point `k / D`, draw
//! `k % D`. Its seed is `splitmix64(seed + (k + 1) * 0x9E3779B97F4A7C15)` (the SplitMix64
//! step), and its random values are drawn in parameter order from ChaCha8 seeded with it,
//! so sample `k` depends only on the master seed and `k`, never on other samples or on how
//! the study is sharded. A truncated normal draws again until the value lies in
//! `[low, high]` (the mean lies within the bounds, so a draw lands there with a positive
//! chance; after [`MAX_REDRAWS`] misses the sweep stops with an error naming the key).

use anyhow::{Result, bail};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::file::{Source, Study};

/// Draws of a truncated normal before giving up.
pub const MAX_REDRAWS: usize = 10_000;

/// One sample: its index, seed and one value per parameter (in the study's order).
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Index in the study, 0..total.
    pub index: usize,
    /// Its own seed.
    pub seed: u64,
    /// The parameters' values.
    pub values: Vec<toml::Value>,
}

/// The seed of sample `index` under master seed `seed`.
pub fn sample_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed.wrapping_add((index as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Which samples a run takes: `index`/`count` of a study split by index modulo `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, 0..count.
    pub index: usize,
    /// Number of shards, >= 1.
    pub count: usize,
}

impl Shard {
    /// The whole study.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// True when sample `k` belongs to this shard.
    pub fn takes(self, k: usize) -> bool {
        k % self.count == self.index
    }
}

impl std::str::FromStr for Shard {
    type Err = anyhow::Error;

    /// `I/N`, with I < N.
    fn from_str(s: &str) -> Result<Shard> {
        let Some((i, n)) = s.split_once('/') else {
            bail!("shard {s:?} is not I/N (e.g. 0/4)");
        };
        let parse = |x: &str, what: &str| {
            x.trim()
                .parse::<usize>()
                .map_err(|e| anyhow::anyhow!("shard {s:?}: {what} {x:?} is not a count: {e}"))
        };
        let (index, count) = (parse(i, "I")?, parse(n, "N")?);
        if count == 0 {
            bail!("shard {s:?}: N = 0 is out of range: allowed 1 or more");
        }
        if index >= count {
            bail!(
                "shard {s:?}: I = {index} is out of range: allowed 0 ..= {}",
                count - 1
            );
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Number of grid points (1 without grids).
pub fn grid_points(study: &Study) -> usize {
    study
        .parameters
        .iter()
        .map(|p| match &p.source {
            Source::Grid(v) => v.len(),
            _ => 1,
        })
        .product()
}

/// Number of samples of the whole study.
pub fn total(study: &Study) -> usize {
    grid_points(study) * study.draws
}

/// Sample `k` of `study`.
pub fn sample(study: &Study, k: usize) -> Result<Sample> {
    let seed = sample_seed(study.seed, k);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Row-major over the grids: the last grid parameter varies fastest.
    let mut point = k / study.draws;
    let mut grid_index = vec![0; study.parameters.len()];
    for (i, p) in study.parameters.iter().enumerate().rev() {
        if let Source::Grid(v) = &p.source {
            grid_index[i] = point % v.len();
            point /= v.len();
        }
    }
    let values = study
        .parameters
        .iter()
        .zip(grid_index)
        .map(|(p, g)| draw(&p.source, g, &mut rng, &p.key))
        .collect::<Result<_>>()?;
    Ok(Sample {
        index: k,
        seed,
        values,
    })
}

fn draw(
    source: &Source,
    grid_index: usize,
    rng: &mut ChaCha8Rng,
    key: &str,
) -> Result<toml::Value> {
    Ok(match source {
        Source::Grid(v) => v[grid_index].clone(),
        Source::Uniform { low, high } => toml::Value::Float(rng.random_range(*low..*high)),
        Source::Integers { low, high } => toml::Value::Integer(rng.random_range(*low..=*high)),
        Source::Normal {
            mean,
            sd,
            low,
            high,
        } => {
            let normal = Normal::new(*mean, *sd)?;
            let x = (0..MAX_REDRAWS)
                .map(|_| normal.sample(rng))
                .find(|x| (*low..=*high).contains(x));
            match x {
                Some(x) => toml::Value::Float(x),
                None => bail!(
                    "`{key}`: {MAX_REDRAWS} draws of normal(mean {mean}, sd {sd}) all fell \
                     outside [{low}, {high}]: widen the bounds or the sd"
                ),
            }
        }
    })
}

/// The samples of `study` that `shard` takes, by index.
pub fn samples(study: &Study, shard: Shard) -> Result<Vec<Sample>> {
    (0..total(study))
        .filter(|&k| shard.takes(k))
        .map(|k| sample(study, k))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn study() -> Study {
        Study::parse(
            "t",
            "scenario = \"seed_4_5_1_line_feed_forward\"\nseed = 5\nsamples = 3\n\
             [[parameters]]\nkey = \"a\"\ngrid = [1, 2]\n\
             [[parameters]]\nkey = \"b\"\ngrid = [\"x\", \"y\", \"z\"]\n\
             [[parameters]]\nkey = \"c\"\ndistribution = \"normal\"\nmean = 0.0\nsd = 1.0\nlow = -0.5\nhigh = 0.5",
            Path::new("."),
        )
        .unwrap()
    }

    #[test]
    fn grids_combine_row_major_with_draws_per_point() {
        let s = study();
        assert_eq!(total(&s), 18);
        let k = sample(&s, 4 * 3 + 2).unwrap();
        assert_eq!(k.values[0], toml::Value::Integer(2));
        assert_eq!(k.values[1], toml::Value::String("y".into()));
        let c = k.values[2].as_float().unwrap();
        assert!((-0.5..=0.5).contains(&c), "{c}");
    }

    #[test]
    fn a_sample_does_not_depend_on_the_others_nor_on_the_shard() {
        let s = study();
        let all = samples(&s, Shard::ALL).unwrap();
        let shard: Shard = "2/4".parse().unwrap();
        let part = samples(&s, shard).unwrap();
        assert_eq!(part.len(), 4);
        for p in &part {
            assert_eq!(p.index % 4, 2);
            assert_eq!(p, &all[p.index]);
        }
        assert_ne!(all[0].seed, all[1].seed);
        assert_ne!(all[0].values[2], all[1].values[2]);
    }

    #[test]
    fn shards_out_of_range_are_refused_with_the_limit() {
        let e = "4/4".parse::<Shard>().unwrap_err().to_string();
        assert!(e.contains("I = 4 is out of range: allowed 0 ..= 3"), "{e}");
        assert!("1/0".parse::<Shard>().is_err());
        assert!("1".parse::<Shard>().is_err());
    }
}
