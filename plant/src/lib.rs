//! The Lynx arm in physics: a rapier3d multibody built from `assets/lynx.urdf`.
