//! Paper 001's arrangement classes (section III-A): how an object stands, from its own box.

use std::fmt;

use super::OrientedBox;

/// Paper 001's arrangement classes, decided from each object's own geometry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum ArrangementClass {
    /// C^h: lying, at least as wide as it is tall.
    Stacked,
    /// C^v: standing, taller than it is wide (a lone object counts as shelved in the paper).
    Shelved,
    /// C^l: tilted with its top to the left.
    DisorganizedLeft,
    /// C^r: tilted with its top to the right.
    DisorganizedRight,
}

impl ArrangementClass {
    pub fn name(self) -> &'static str {
        match self {
            ArrangementClass::Stacked => "stacked",
            ArrangementClass::Shelved => "shelved",
            ArrangementClass::DisorganizedLeft => "disorganized-left",
            ArrangementClass::DisorganizedRight => "disorganized-right",
        }
    }
}

impl fmt::Display for ArrangementClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Tilt from upright (radians) beyond which an object counts as disorganized: 10 degrees.
const TILT: f64 = 0.1745;

/// The class of one object from its box: the box axis nearest to vertical decides whether it is
/// tilted, and which way its top leans.
pub fn classify(b: &OrientedBox) -> ArrangementClass {
    let up = (0..3)
        .map(|k| {
            let axis = b.rotation * nalgebra::Vector3::ith(k, 1.0);
            if axis.z < 0.0 { -axis } else { axis }
        })
        .max_by(|a, b| a.z.total_cmp(&b.z))
        .expect("three axes");
    let tilt = up.z.clamp(-1.0, 1.0).acos();
    if tilt > TILT {
        if up.x > 0.0 {
            ArrangementClass::DisorganizedRight
        } else {
            ArrangementClass::DisorganizedLeft
        }
    } else {
        let (lo, hi) = b.aabb();
        if hi.z - lo.z > hi.x - lo.x {
            ArrangementClass::Shelved
        } else {
            ArrangementClass::Stacked
        }
    }
}
