//! Shelf replenishment after paper 001 section 2.3: arrangement classes and the placement
//! candidates B_top, B_left, B_right (eqs. 2-4).
//!
//! Everything here lives in the front view of the shelf, in millimetres, in the paper's
//! (x, y, w, h) = (centre x, centre y, width, height) convention. x runs to the right along the
//! shelf (the world x); y runs *down* from the shelf's top board (y = shelf height - z), as the
//! paper's image coordinates do, so that eqs. 2-4 read exactly as printed.
//!
//! The paper contradicts itself on the sides: eq. 3, named B_right, puts the candidate at
//! x_i - w_i/2 - w'/2 - g, which is left of B_i in the camera's view, and eq. 4, named B_left, to
//! its right. Cairn keeps both formulas and names each candidate by where it lies as the camera
//! (and the operator) sees it: `left` is eq. 3, `right` is eq. 4.

pub mod planner;

use crate::scene::{ObjectId, OrientedBox, Scene, Shelf};

pub use planner::{ReplenishError, ReplenishRequest, plan_replenish};

/// A rectangle in the front view: centre, width, height (mm, y down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrontBox {
    pub x: f64,
    pub y: f64,
    pub w: f64,
    pub h: f64,
}

impl FrontBox {
    /// The front view of a 3D box: its world-axis bounds in x and z.
    pub fn of(b: &OrientedBox, shelf: &Shelf) -> Self {
        let (lo, hi) = b.aabb();
        let mm = 1000.0;
        Self {
            x: (lo.x + hi.x) / 2.0 * mm,
            y: (shelf.height - (lo.z + hi.z) / 2.0) * mm,
            w: (hi.x - lo.x) * mm,
            h: (hi.z - lo.z) * mm,
        }
    }

    fn left(&self) -> f64 {
        self.x - self.w / 2.0
    }
    fn right(&self) -> f64 {
        self.x + self.w / 2.0
    }
    fn top(&self) -> f64 {
        self.y - self.h / 2.0
    }
    fn bottom(&self) -> f64 {
        self.y + self.h / 2.0
    }

    /// Whether the two rectangles share area, by more than half a millimetre each way: touching
    /// edges do not count, nor do the slivers by which settled boxes lean into each other.
    pub fn overlaps(&self, other: &FrontBox) -> bool {
        const EPS: f64 = 0.5;
        self.left() + EPS < other.right()
            && other.left() + EPS < self.right()
            && self.top() + EPS < other.bottom()
            && other.top() + EPS < self.bottom()
    }

    /// Whether the rectangle lies within the shelf's front opening, give or take half a
    /// millimetre: settled boxes sink into the floor by a fraction of one, and a candidate
    /// aligned with their bottom must not count as outside for it.
    pub fn inside(&self, shelf: &Shelf) -> bool {
        let (w, h) = (shelf.width * 1000.0, shelf.height * 1000.0);
        const EPS: f64 = 0.5;
        self.left() >= -EPS
            && self.right() <= w + EPS
            && self.top() >= -EPS
            && self.bottom() <= h + EPS
    }

    pub fn as_array(&self) -> [f64; 4] {
        [self.x, self.y, self.w, self.h]
    }
}

/// Paper 001's arrangement classes live with the boxes they classify: perception's
/// evaluation scores them too.
pub use crate::scene::{ArrangementClass, classify};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Top,
    Left,
    Right,
}

impl Side {
    pub fn name(self) -> &'static str {
        match self {
            Side::Top => "top",
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// A placement candidate next to one object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub object: ObjectId,
    pub side: Side,
    pub area: FrontBox,
    /// No object's front view overlaps it.
    pub free: bool,
    /// It lies within the shelf.
    pub inside: bool,
}

/// Eq. 2: the area on top of B_i for an object of w' x h' with finger margin g.
pub fn top(b: &FrontBox, w: f64, h: f64, g: f64) -> FrontBox {
    FrontBox {
        x: b.x - b.w / 2.0 + w / 2.0,
        y: b.y - b.h / 2.0 - h / 2.0 - g,
        w: w + 2.0 * g,
        h,
    }
}

/// Eq. 3 (printed as B_right): the area beside B_i towards smaller x.
pub fn left(b: &FrontBox, w: f64, h: f64, g: f64) -> FrontBox {
    FrontBox {
        x: b.x - b.w / 2.0 - w / 2.0 - g,
        y: b.y + b.h / 2.0 - h / 2.0,
        w: w + 2.0 * g,
        h,
    }
}

/// Eq. 4 (printed as B_left): the area beside B_i towards larger x.
pub fn right(b: &FrontBox, w: f64, h: f64, g: f64) -> FrontBox {
    FrontBox {
        x: b.x + b.w / 2.0 + w / 2.0 + g,
        y: b.y + b.h / 2.0 - h / 2.0,
        w: w + 2.0 * g,
        h,
    }
}

/// Every object's front box and class, in id order.
pub fn arrangement(scene: &Scene) -> Vec<(ObjectId, FrontBox, ArrangementClass)> {
    scene
        .boxes()
        .iter()
        .map(|(id, b)| (*id, FrontBox::of(b, &scene.shelf), classify(b)))
        .collect()
}

/// The placement candidates for a new object of w x h mm with finger margin g mm: B_top for
/// stacked objects, B_left and B_right for shelved ones (paper 001 2.3); disorganized objects
/// get none until they are set straight. Candidates outside the shelf are kept, marked
/// `inside: false`, so that the operator sees why they are not used.
pub fn candidates(scene: &Scene, w: f64, h: f64, g: f64) -> Vec<Candidate> {
    let objects = arrangement(scene);
    let mut out = Vec::new();
    for (id, b, class) in &objects {
        let areas: Vec<(Side, FrontBox)> = match class {
            ArrangementClass::Stacked => vec![(Side::Top, top(b, w, h, g))],
            ArrangementClass::Shelved => {
                vec![
                    (Side::Left, left(b, w, h, g)),
                    (Side::Right, right(b, w, h, g)),
                ]
            }
            _ => Vec::new(),
        };
        for (side, area) in areas {
            out.push(Candidate {
                object: *id,
                side,
                area,
                free: !objects.iter().any(|(_, other, _)| other.overlaps(&area)),
                inside: area.inside(&scene.shelf),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::rotation_from_euler_xyz_degrees;
    use nalgebra::{Point3, Vector3};

    #[test]
    fn equations_2_to_4_for_a_known_box() {
        // B_i = (100, 200, 60, 40), w' = 50, h' = 30, g = 10.
        let b = FrontBox {
            x: 100.0,
            y: 200.0,
            w: 60.0,
            h: 40.0,
        };
        assert_eq!(
            top(&b, 50.0, 30.0, 10.0).as_array(),
            [95.0, 155.0, 70.0, 30.0]
        );
        assert_eq!(
            left(&b, 50.0, 30.0, 10.0).as_array(),
            [35.0, 205.0, 70.0, 30.0]
        );
        assert_eq!(
            right(&b, 50.0, 30.0, 10.0).as_array(),
            [165.0, 205.0, 70.0, 30.0]
        );
    }

    #[test]
    fn front_boxes_measure_down_from_the_top_board() {
        let shelf = Shelf::default();
        let b =
            OrientedBox::axis_aligned(Point3::new(0.1, 0.1, 0.03), Vector3::new(0.08, 0.06, 0.06));
        let f = FrontBox::of(&b, &shelf);
        assert!((f.x - 100.0).abs() < 1e-9 && (f.y - 300.0).abs() < 1e-9);
        assert!((f.w - 80.0).abs() < 1e-9 && (f.h - 60.0).abs() < 1e-9);
        assert!(f.inside(&shelf));
    }

    #[test]
    fn classes_from_geometry() {
        let at = |size: [f64; 3], rot: [f64; 3]| {
            OrientedBox::new(
                Point3::new(0.1, 0.1, 0.1),
                Vector3::new(size[0], size[1], size[2]),
                rotation_from_euler_xyz_degrees(rot),
            )
        };
        assert_eq!(
            classify(&at([0.04, 0.1, 0.15], [0.0; 3])),
            ArrangementClass::Shelved
        );
        assert_eq!(
            classify(&at([0.15, 0.1, 0.04], [0.0; 3])),
            ArrangementClass::Stacked
        );
        // Rotating about y by a positive angle tips the top towards +x.
        assert_eq!(
            classify(&at([0.04, 0.1, 0.15], [0.0, 20.0, 0.0])),
            ArrangementClass::DisorganizedRight
        );
        assert_eq!(
            classify(&at([0.04, 0.1, 0.15], [0.0, -20.0, 0.0])),
            ArrangementClass::DisorganizedLeft
        );
        // A box lying on its side is upright along another axis, not tilted.
        assert_eq!(
            classify(&at([0.04, 0.1, 0.15], [0.0, 90.0, 0.0])),
            ArrangementClass::Stacked
        );
    }

    #[test]
    fn candidates_know_free_and_inside() {
        let scene = crate::testing::built(
            &[
                (1, [0.05, 0.1, 0.075], [0.04, 0.1, 0.15]),
                (2, [0.094, 0.1, 0.075], [0.04, 0.1, 0.15]),
                (3, [0.25, 0.1, 0.02], [0.15, 0.1, 0.04]),
            ],
            160,
            120,
        );
        let c = candidates(&scene, 40.0, 100.0, 5.0);
        let find = |o, side| *c.iter().find(|c| c.object == o && c.side == side).unwrap();
        // Book 1's left candidate is cut off by the wall; its right one runs into book 2.
        assert!(!find(1, Side::Left).inside);
        assert!(!find(1, Side::Right).free);
        // Book 2's right side is open shelf.
        let open = find(2, Side::Right);
        assert!(open.free && open.inside, "{open:?}");
        // The lying box gets a top candidate only.
        assert!(
            c.iter()
                .filter(|c| c.object == 3)
                .all(|c| c.side == Side::Top)
        );
        assert!(find(3, Side::Top).free);
    }
}
