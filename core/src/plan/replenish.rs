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

use std::fmt;

use crate::scene::{ObjectId, OrientedBox, Scene, Shelf};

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

    /// Whether the two rectangles share area (touching edges do not count).
    pub fn overlaps(&self, other: &FrontBox) -> bool {
        self.left() < other.right()
            && other.left() < self.right()
            && self.top() < other.bottom()
            && other.top() < self.bottom()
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

/// Paper 001's arrangement classes, decided here from each object's own geometry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ReplenishError {
    #[error("the new object's size and margin must be positive millimetres")]
    BadSize,
    #[error(
        "no placement candidate is free and inside the shelf ({0} candidates); making room \
         (bimanual replenishment) is not available yet"
    )]
    NoFreeCandidate(usize),
}

/// Simple replenishment (paper 001 2.3.1): a plan that places a new object of w x h mm (front
/// view) and `depth` mm deep at the centre of a free placement candidate inside the shelf, the
/// lowest one first (a resting place on the floor before one on a stack), then leftmost. The new
/// object takes the next free id and the depth position of the object it goes beside.
pub fn plan_simple(
    scene: &Scene,
    scene_name: &str,
    w: f64,
    h: f64,
    depth: f64,
    g: f64,
) -> Result<super::Plan, ReplenishError> {
    use super::{Action, Arm, Plan, Step, Task};
    if !([w, h, depth].iter().all(|v| v.is_finite() && *v > 0.0) && g.is_finite() && g >= 0.0) {
        return Err(ReplenishError::BadSize);
    }
    let all = candidates(scene, w, h, g);
    let mut usable: Vec<&Candidate> = all.iter().filter(|c| c.free && c.inside).collect();
    usable.sort_by(|a, b| {
        b.area
            .y
            .total_cmp(&a.area.y)
            .then(a.area.x.total_cmp(&b.area.x))
    });
    let Some(best) = usable.first() else {
        return Err(ReplenishError::NoFreeCandidate(all.len()));
    };
    let beside = scene.object(best.object).and_then(|o| o.box3d);
    let y = beside.map_or(depth / 2000.0 + 0.01, |b| b.center.y);
    let bottom = (scene.shelf.height * 1000.0 - (best.area.y + best.area.h / 2.0)) / 1000.0;
    let pose = OrientedBox::axis_aligned(
        nalgebra::Point3::new(
            best.area.x / 1000.0,
            y,
            bottom.max(0.0) + h / 2000.0 + 0.001,
        ),
        nalgebra::Vector3::new(w / 1000.0, depth / 1000.0, h / 1000.0),
    );
    let id = scene.objects.iter().map(|o| o.id).max().unwrap_or(0) + 1;
    let mut step = Step::new(Action::Place, id, Arm::Right);
    step.pose = Some(pose);
    Ok(Plan {
        scene: scene_name.to_string(),
        task: Task::Replenish,
        planner: "simple".to_string(),
        steps: vec![step],
    })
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

#[cfg(test)]
mod replenish_tests {
    use super::*;
    use crate::plan::simulate::{SimulateOptions, simulate};

    #[test]
    fn a_new_book_goes_into_the_gap_and_stays() {
        let scene = crate::testing::built(
            &[
                (1, [0.05, 0.1, 0.075], [0.04, 0.1, 0.15]),
                (2, [0.094, 0.1, 0.075], [0.04, 0.1, 0.15]),
            ],
            160,
            120,
        );
        let plan = plan_simple(&scene, "row", 40.0, 120.0, 100.0, 5.0).unwrap();
        assert_eq!(plan.steps.len(), 1);
        let pose = plan.steps[0].pose.unwrap();
        assert_eq!(plan.steps[0].object, 3);
        // Beside book 2, on the floor, inside the shelf.
        assert!(pose.center.x > 0.114 && pose.center.x < 0.33);
        assert!((pose.center.z - 0.061).abs() < 0.002, "{pose:?}");
        assert!(crate::plan::check(&plan, &scene, std::path::Path::new("PLAN.json")).is_empty());
        let report = simulate(&scene, &plan, &SimulateOptions::default()).unwrap();
        assert!(report.success, "{report:?}");
    }

    #[test]
    fn a_full_shelf_has_no_simple_place() {
        let scene = crate::testing::built(&[(1, [0.165, 0.14, 0.16], [0.33, 0.2, 0.32])], 160, 120);
        assert!(matches!(
            plan_simple(&scene, "full", 40.0, 120.0, 100.0, 5.0),
            Err(ReplenishError::NoFreeCandidate(_))
        ));
        assert_eq!(
            plan_simple(&scene, "full", -1.0, 1.0, 1.0, 1.0),
            Err(ReplenishError::BadSize)
        );
    }
}
