//! Packing the shelf's objects into a goal bin, after paper 002: a tight grid goal arrangement
//! for cuboids (section III), a pick order, and placement by point-cloud adaptive pushing
//! (section V-C, Fig. 4).
//!
//! The paper picks top-down from a pile, highest first. Objects on a shelf come out of its front,
//! where the highest-first order drops what it leaves unsupported (the clearing benchmark shows
//! it), so the pick order here is a clearing planner's safe order; the paper's height order stays
//! available as that planner (`height-order`).
//!
//! Each object rests in the bin on its largest face, long side along x; the goal is filled in
//! rows from the bin's front-left corner, one layer. Before an object is placed, the bin as it
//! stands after the previous placements (rehearsed in the physics twin, seen by a camera above
//! the bin) gives the point cloud; the goal pose, grown by 2 epsilon, is moved along the sum of
//! the vectors from the points inside it to its centre until no point is inside: that is the
//! pre-push pose. The plan places the object there and pushes it to its goal pose.

use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::planners::{ClearPlanner, PlannerConfig, PlanningError, plan_clear};
use super::{Action, Plan, Step, Task};
use crate::collapse::CollapsePredictor;
use crate::scene::{Camera, Intrinsics, ObjectId, OrientedBox, Problem, Scene};
use crate::sim::PhysicsTwin;

/// The goal bin: an open box standing still outside the shelf, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bin {
    /// The inner front-left-bottom corner, metres.
    pub origin: Point3<f64>,
    /// Inner width (x), depth (y) and height (z), metres.
    pub size: Vector3<f64>,
    /// Wall and floor thickness, metres.
    pub wall: f64,
}

/// The bin as BIN.json and plans write it: millimetres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BinJson {
    pub origin: [f64; 3],
    pub size: [f64; 3],
    #[serde(default = "default_wall")]
    pub wall: f64,
}

fn default_wall() -> f64 {
    10.0
}

fn join(parent: &str, field: &str) -> String {
    if parent.is_empty() {
        field.to_string()
    } else {
        format!("{parent}.{field}")
    }
}

/// Whether a point lies inside a box.
fn inside(b: &OrientedBox, p: &Point3<f64>) -> bool {
    let local = b.rotation.inverse() * (p - b.center);
    let half = b.size / 2.0;
    local.x.abs() <= half.x && local.y.abs() <= half.y && local.z.abs() <= half.z
}

#[derive(Debug, thiserror::Error)]
pub enum PackError {
    #[error("{}", crate::scene::format::join_problems(.0))]
    Bin(Vec<Problem>),
    #[error("the scene has objects without 3D boxes ({0:?}); packing needs their sizes")]
    NeedsBoxes(Vec<ObjectId>),
    #[error(
        "objects {objects:?} do not fit in one layer of the bin ({width:.0} x {depth:.0} mm \
         floor) after the others"
    )]
    DoesNotFit {
        objects: Vec<ObjectId>,
        width: f64,
        depth: f64,
    },
    #[error(
        "object {0}: no collision-free pre-push pose near its goal (the bin around it is too \
         full)"
    )]
    NoPrePush(ObjectId),
    #[error(transparent)]
    Planning(#[from] PlanningError),
}

impl Bin {
    pub fn to_json(&self) -> BinJson {
        let mm = |v: f64| (v * 1e6).round() / 1e3;
        BinJson {
            origin: [mm(self.origin.x), mm(self.origin.y), mm(self.origin.z)],
            size: [mm(self.size.x), mm(self.size.y), mm(self.size.z)],
            wall: mm(self.wall),
        }
    }

    /// Checks the bin's numbers: finite, positive sizes and wall. `origin` names the file and
    /// `field` the bin's place in it in problems.
    pub fn from_json(j: &BinJson, origin: &Path, field: &str) -> Result<Bin, Vec<Problem>> {
        let mut problems = Vec::new();
        let mut problem = |f: &str, message: String| {
            problems.push(Problem {
                file: origin.to_path_buf(),
                field: join(field, f),
                message,
            })
        };
        if !j.origin.iter().all(|v| v.is_finite()) {
            problem("origin", "must be three finite millimetre values".into());
        }
        if !j.size.iter().all(|v| v.is_finite() && *v > 0.0) {
            problem("size", "must be three positive millimetre values".into());
        }
        if !(j.wall.is_finite() && j.wall > 0.0) {
            problem(
                "wall",
                format!("must be a positive thickness, got {}", j.wall),
            );
        }
        if !problems.is_empty() {
            return Err(problems);
        }
        Ok(Bin {
            origin: Point3::from(Vector3::from(j.origin) / 1000.0),
            size: Vector3::from(j.size) / 1000.0,
            wall: j.wall / 1000.0,
        })
    }

    /// A problem when the bin overlaps the shelf or its walls (as the physics twin builds them).
    pub fn shelf_problem(&self, scene: &Scene, origin: &Path, field: &str) -> Option<Problem> {
        let (lo, hi) = self.outer();
        let s = &scene.shelf;
        let t = crate::sim::SHELF_WALL;
        let overlaps = lo.x < s.width + t
            && hi.x > -t
            && lo.y < s.depth + t
            && hi.y > 0.0
            && lo.z < s.height + t
            && hi.z > -t;
        overlaps.then(|| Problem {
            file: origin.to_path_buf(),
            field: join(field, "origin"),
            message: format!(
                "the bin overlaps the shelf and its walls (x {:.0}..{:.0}, y 0..{:.0}, z \
                 {:.0}..{:.0} mm); put it beside or in front of the shelf",
                -t * 1000.0,
                (s.width + t) * 1000.0,
                (s.depth + t) * 1000.0,
                -t * 1000.0,
                (s.height + t) * 1000.0
            ),
        })
    }

    /// Reads BIN.json.
    pub fn load(path: &Path, scene: &Scene) -> Result<Bin, PackError> {
        let fail = |field: String, message: String| {
            PackError::Bin(vec![Problem {
                file: path.to_path_buf(),
                field,
                message,
            }])
        };
        let text = std::fs::read_to_string(path).map_err(|e| {
            fail(
                String::new(),
                match e.kind() {
                    std::io::ErrorKind::NotFound => "missing".into(),
                    _ => format!("unreadable: {e}"),
                },
            )
        })?;
        let mut de = serde_json::Deserializer::from_str(&text);
        let j: BinJson = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let field = e.path().to_string();
            let field = if field == "." { String::new() } else { field };
            fail(field, e.into_inner().to_string())
        })?;
        let bin = Bin::from_json(&j, path, "").map_err(PackError::Bin)?;
        match bin.shelf_problem(scene, path, "") {
            Some(p) => Err(PackError::Bin(vec![p])),
            None => Ok(bin),
        }
    }

    /// The bin's outer bounds, walls and floor included.
    pub fn outer(&self) -> (Point3<f64>, Point3<f64>) {
        let w = Vector3::new(self.wall, self.wall, self.wall);
        let lo = self.origin - w;
        let hi = self.origin + self.size + Vector3::new(self.wall, self.wall, 0.0);
        (lo, hi)
    }

    /// The floor and the four walls as boxes, for the physics twin and the renderer.
    pub fn walls(&self) -> Vec<OrientedBox> {
        let (o, s, t) = (self.origin, self.size, self.wall);
        let slab = |c: [f64; 3], e: [f64; 3]| {
            OrientedBox::axis_aligned(
                Point3::new(c[0], c[1], c[2]),
                Vector3::new(e[0], e[1], e[2]),
            )
        };
        let mid = o + s / 2.0;
        vec![
            slab(
                [mid.x, mid.y, o.z - t / 2.0],
                [s.x + 2.0 * t, s.y + 2.0 * t, t],
            ),
            slab([o.x - t / 2.0, mid.y, mid.z], [t, s.y + 2.0 * t, s.z]),
            slab([o.x + s.x + t / 2.0, mid.y, mid.z], [t, s.y + 2.0 * t, s.z]),
            slab([mid.x, o.y - t / 2.0, mid.z], [s.x, t, s.z]),
            slab([mid.x, o.y + s.y + t / 2.0, mid.z], [s.x, t, s.z]),
        ]
    }

    /// Whether a point lies in the bin's inner volume (open at the top), give or take `slack`.
    pub fn contains(&self, p: &Point3<f64>, slack: f64) -> bool {
        let hi = self.origin + self.size;
        p.x >= self.origin.x - slack
            && p.x <= hi.x + slack
            && p.y >= self.origin.y - slack
            && p.y <= hi.y + slack
            && p.z >= self.origin.z - slack
    }

    /// A camera above the bin looking straight down, the bin filling most of the image.
    fn camera(&self, width: u32, height: u32) -> Camera {
        let standoff = 0.4 + self.size.z;
        let half = 0.5 * (self.size.x + 2.0 * self.wall).max(self.size.y + 2.0 * self.wall);
        let f = 0.9 * 0.5 * f64::from(width.min(height)) * standoff / half;
        // Columns: image x -> world +x, image y (down) -> world -y, optical axis -> world -z.
        let axes = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        let rotation =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(axes));
        let centre = self.origin + self.size / 2.0;
        Camera {
            width,
            height,
            intrinsics: Intrinsics {
                fx: f,
                fy: f,
                cx: (f64::from(width) - 1.0) * 0.5,
                cy: (f64::from(height) - 1.0) * 0.5,
            },
            pose: Isometry3::from_parts(
                Translation3::new(centre.x, centre.y, self.origin.z + standoff),
                rotation,
            ),
        }
    }
}

/// Tuning of the goal arrangement and the adaptive push.
#[derive(Debug, Clone, PartialEq)]
pub struct PackConfig {
    /// Gap between neighbours and to the walls in the goal arrangement, metres.
    pub gap: f64,
    /// The placement uncertainty epsilon: the model grows by 2 epsilon per dimension, metres.
    pub epsilon: f64,
    /// Length of one move of the model along the displacement, metres.
    pub step: f64,
    /// Moves before giving up on a pre-push pose.
    pub max_moves: usize,
    /// Spacing of the points that stand for the bin's inner walls, metres.
    pub wall_spacing: f64,
    /// Resolution of the camera above the bin.
    pub width: u32,
    pub height: u32,
}

impl Default for PackConfig {
    fn default() -> Self {
        Self {
            gap: 0.001,
            epsilon: 0.005,
            step: 0.001,
            max_moves: 300,
            wall_spacing: 0.002,
            width: 320,
            height: 240,
        }
    }
}

/// An object resting on its largest face, its longest side along x.
pub fn resting(size: &Vector3<f64>) -> Vector3<f64> {
    let mut s = [size.x, size.y, size.z];
    s.sort_by(|a, b| b.total_cmp(a));
    Vector3::new(s[0], s[1], s[2])
}

/// The grid goal arrangement: objects in the given order, each resting on its largest face,
/// filled in rows along x from the bin's front-left corner, one layer.
pub fn goal_arrangement(
    bin: &Bin,
    objects: &[(ObjectId, Vector3<f64>)],
    gap: f64,
) -> Result<Vec<(ObjectId, OrientedBox)>, PackError> {
    let mut out = Vec::with_capacity(objects.len());
    let mut misfits = Vec::new();
    let (mut x, mut y, mut row_depth) = (gap, gap, 0.0f64);
    for (id, size) in objects {
        let s = resting(size);
        if x + s.x + gap > bin.size.x && x > gap {
            y += row_depth + gap;
            x = gap;
            row_depth = 0.0;
        }
        if x + s.x + gap > bin.size.x || y + s.y + gap > bin.size.y || s.z > bin.size.z {
            misfits.push(*id);
            continue;
        }
        let centre = bin.origin + Vector3::new(x + s.x / 2.0, y + s.y / 2.0, s.z / 2.0 + 0.0005);
        out.push((*id, OrientedBox::axis_aligned(centre, s)));
        x += s.x + gap;
        row_depth = row_depth.max(s.y);
    }
    if misfits.is_empty() {
        Ok(out)
    } else {
        Err(PackError::DoesNotFit {
            objects: misfits,
            width: bin.size.x * 1000.0,
            depth: bin.size.y * 1000.0,
        })
    }
}

/// What the camera above the bin sees of the objects in it, as world points above the bin's
/// floor and within its outer bounds, plus the inner faces of its walls sampled on a grid (the
/// bin is fixed and known; a camera straight above sees its walls edge-on).
pub fn point_cloud(
    bin: &Bin,
    scene: &Scene,
    boxes: &[(ObjectId, OrientedBox)],
    config: &PackConfig,
) -> Vec<Point3<f64>> {
    let camera = bin.camera(config.width, config.height);
    let r = crate::render::render(&camera, &scene.shelf, boxes);
    let (lo, hi) = bin.outer();
    let floor = bin.origin.z + 0.002;
    let mut points: Vec<Point3<f64>> = r
        .depth
        .enumerate_pixels()
        .filter(|(_, _, d)| d.0[0] > 0.0)
        .map(|(u, v, d)| camera.unproject(f64::from(u), f64::from(v), f64::from(d.0[0])))
        .filter(|p| p.z > floor && p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y)
        .collect();
    let (o, s, step) = (bin.origin, bin.size, config.wall_spacing);
    let n = |len: f64| (len / step).ceil() as usize + 1;
    for kz in 1..n(s.z) {
        let z = o.z + (kz as f64 * step).min(s.z);
        for kx in 0..n(s.x) {
            let x = o.x + (kx as f64 * step).min(s.x);
            points.push(Point3::new(x, o.y, z));
            points.push(Point3::new(x, o.y + s.y, z));
        }
        for ky in 0..n(s.y) {
            let y = o.y + (ky as f64 * step).min(s.y);
            points.push(Point3::new(o.x, y, z));
            points.push(Point3::new(o.x + s.x, y, z));
        }
    }
    points
}

/// The points inside the model grown by 2 epsilon per dimension.
fn collisions<'a>(
    model: &OrientedBox,
    cloud: &'a [Point3<f64>],
    epsilon: f64,
) -> Vec<&'a Point3<f64>> {
    let half = model.size / 2.0 + Vector3::repeat(epsilon);
    let inverse = model.rotation.inverse();
    cloud
        .iter()
        .filter(|p| {
            let local = inverse * (*p - model.center);
            local.x.abs() <= half.x && local.y.abs() <= half.y && local.z.abs() <= half.z
        })
        .collect()
}

/// Paper 002 Fig. 4: from the goal pose, move the grown model along the summed collision vectors
/// (from each point inside it to its centre, in the horizontal plane), recomputed after every
/// move, until no point is inside. `None` when that takes more than the allowed moves.
pub fn pre_push_pose(
    goal: &OrientedBox,
    cloud: &[Point3<f64>],
    config: &PackConfig,
) -> Option<OrientedBox> {
    let mut model = *goal;
    for _ in 0..=config.max_moves {
        let inside = collisions(&model, cloud, config.epsilon);
        if inside.is_empty() {
            return Some(model);
        }
        let mut v: Vector3<f64> = inside.iter().map(|p| model.center - **p).sum();
        v.z = 0.0;
        if v.norm() < 1e-9 {
            // Squeezed evenly from all sides: there is no way out.
            return None;
        }
        model.center += v.normalize() * config.step;
    }
    None
}

/// Plans packing every object of the scene into the bin: each comes out of the shelf in the
/// clearing planner's order, is placed at its pre-push pose and pushed to its goal.
pub fn plan_pack(
    scene: &Scene,
    scene_name: &str,
    bin: &Bin,
    order: ClearPlanner,
    predictor: &dyn CollapsePredictor,
    config: &PlannerConfig,
    pack: &PackConfig,
) -> Result<Plan, PackError> {
    let missing = scene.objects_without_boxes();
    if !missing.is_empty() {
        return Err(PackError::NeedsBoxes(missing));
    }
    // Fail early, before any planning, when the objects cannot all fit.
    let sizes: Vec<(ObjectId, Vector3<f64>)> =
        scene.boxes().iter().map(|(id, b)| (*id, b.size)).collect();
    goal_arrangement(bin, &sizes, pack.gap)?;
    let clearing = plan_clear(scene, scene_name, order, predictor, config)?;
    let picked: Vec<(ObjectId, Vector3<f64>)> = clearing
        .steps
        .iter()
        .filter(|s| s.action == Action::Extract)
        .filter_map(|s| sizes.iter().find(|(id, _)| *id == s.object).copied())
        .collect();
    let goals = goal_arrangement(bin, &picked, pack.gap)?;
    // The bin, rehearsed: what the camera sees before each placement is what the previous
    // placements and pushes left there.
    let mut twin = PhysicsTwin::new(&scene.shelf, &[], &config.sim);
    for w in bin.walls() {
        twin.add_fixture(&w);
    }
    let wall_ids: Vec<(ObjectId, OrientedBox)> = bin
        .walls()
        .into_iter()
        .map(|w| (ObjectId::MAX, w))
        .collect();
    let mut steps = Vec::with_capacity(clearing.steps.len() * 3);
    for extract in clearing.steps {
        let id = extract.object;
        let arm = extract.arm;
        steps.push(extract);
        let Some((_, goal)) = goals.iter().find(|(g, _)| *g == id) else {
            continue;
        };
        let mut seen = twin.boxes();
        seen.extend(wall_ids.iter().copied());
        let cloud = point_cloud(bin, scene, &seen, pack);
        let pre = pre_push_pose(goal, &cloud, pack).ok_or(PackError::NoPrePush(id))?;
        let mut place = Step::new(Action::Place, id, arm);
        place.pose = Some(pre);
        let mut push = Step::new(Action::Push, id, arm);
        push.pose = Some(*goal);
        twin.add_box(id, &pre);
        twin.settle();
        twin.push(id, &goal.center, PUSH_SPEED);
        twin.settle();
        steps.push(place);
        steps.push(push);
    }
    Ok(Plan {
        scene: scene_name.to_string(),
        task: Task::Pack { bin: *bin },
        planner: order.name().to_string(),
        steps,
    })
}

/// Pushing speed, m/s: slow, as pushes into tight spots are.
pub const PUSH_SPEED: f64 = 0.05;

/// How far an object's centre may be from a goal pose and still fill it (eq. 1's epsilon for
/// judging the result), metres.
pub const FILL_TOLERANCE: f64 = 0.01;

/// How well a packing turned out: eq. 1 and paper 002's accuracy measure.
#[derive(Debug, Clone, PartialEq)]
pub struct PackReport {
    pub goals: usize,
    /// Goal poses with some object's centre within [`FILL_TOLERANCE`] (unlabelled, eq. 1).
    pub filled: usize,
    /// Share of the goal arrangement's volume that no object occupies, on a 2 mm voxel grid.
    pub unoccupied: f64,
}

/// Judges the final boxes against the goal poses.
pub fn judge(goals: &[OrientedBox], boxes: &[(ObjectId, OrientedBox)]) -> PackReport {
    let filled = goals
        .iter()
        .filter(|g| {
            boxes.iter().any(|(_, b)| {
                (b.center - g.center).norm() <= FILL_TOLERANCE
                    && (resting(&b.size).z - g.size.z).abs() < 0.002
            })
        })
        .count();
    let voxel = 0.002;
    let (mut total, mut empty) = (0usize, 0usize);
    for g in goals {
        let (lo, hi) = g.aabb();
        let n = |a: f64, b: f64| ((b - a) / voxel).floor() as usize;
        for i in 0..n(lo.x, hi.x) {
            for j in 0..n(lo.y, hi.y) {
                for k in 0..n(lo.z, hi.z) {
                    let p =
                        lo + Vector3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * voxel;
                    total += 1;
                    if !boxes.iter().any(|(_, b)| inside(b, &p)) {
                        empty += 1;
                    }
                }
            }
        }
    }
    PackReport {
        goals: goals.len(),
        filled,
        unoccupied: if total == 0 {
            0.0
        } else {
            empty as f64 / total as f64
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collapse::geometric::GeometricPredictor;
    use crate::plan::simulate::{SimulateOptions, simulate};

    /// A 200 x 170 x 80 mm bin beside the shelf, its floor level with the shelf's.
    fn bin() -> Bin {
        Bin {
            origin: Point3::new(0.5, 0.05, 0.0),
            size: Vector3::new(0.2, 0.17, 0.08),
            wall: 0.01,
        }
    }

    #[test]
    fn the_goal_is_a_tight_grid_from_the_front_left_corner() {
        let sizes = [
            (1, Vector3::new(0.06, 0.08, 0.09)),
            (2, Vector3::new(0.09, 0.06, 0.08)),
            (3, Vector3::new(0.08, 0.06, 0.09)),
        ];
        let goals = goal_arrangement(&bin(), &sizes, 0.001).unwrap();
        // Each on its largest face: 90 x 80 x 60.
        for (_, g) in &goals {
            assert_eq!(g.size, Vector3::new(0.09, 0.08, 0.06));
        }
        let c = |k: usize| goals[k].1.center - bin().origin;
        assert!((c(0) - Vector3::new(0.046, 0.041, 0.0305)).norm() < 1e-9);
        assert!((c(1) - Vector3::new(0.137, 0.041, 0.0305)).norm() < 1e-9);
        // The third does not fit beside them (1 + 90 + 1 + 90 + 1 + 90 > 200): next row.
        assert!((c(2) - Vector3::new(0.046, 0.122, 0.0305)).norm() < 1e-9);
        let too_many: Vec<_> = (1..=5).map(|id| (id, sizes[0].1)).collect();
        match goal_arrangement(&bin(), &too_many, 0.001) {
            Err(PackError::DoesNotFit { objects, .. }) => assert_eq!(objects, vec![5]),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_pre_push_pose_backs_away_from_what_is_near_the_goal() {
        let config = PackConfig::default();
        let goal =
            OrientedBox::axis_aligned(Point3::new(0.0, 0.0, 0.03), Vector3::new(0.1, 0.1, 0.06));
        assert_eq!(pre_push_pose(&goal, &[], &config), Some(goal));
        // A neighbour's top face 2 mm right of the goal.
        let cloud: Vec<Point3<f64>> = (0..20)
            .map(|k| {
                Point3::new(
                    0.052 + 0.001 * (k % 4) as f64,
                    -0.038 + 0.004 * k as f64,
                    0.06,
                )
            })
            .collect();
        let pre = pre_push_pose(&goal, &cloud, &config).unwrap();
        let moved = pre.center - goal.center;
        assert!(
            moved.x < -0.002 && moved.y.abs() < 0.002 && moved.z == 0.0,
            "{moved:?}"
        );
        assert!(collisions(&pre, &cloud, config.epsilon).is_empty());
        // Hemmed in evenly on both sides, there is no way out.
        let mut both = cloud.clone();
        both.extend(cloud.iter().map(|p| Point3::new(-p.x, p.y, p.z)));
        assert_eq!(pre_push_pose(&goal, &both, &config), None);
    }

    #[test]
    fn a_bin_in_the_shelf_is_refused_by_field() {
        let scene = crate::testing::column(80, 60);
        let inside = BinJson {
            origin: [100.0, 50.0, 0.0],
            size: [100.0, 100.0, 50.0],
            wall: 10.0,
        };
        let in_shelf = Bin::from_json(&inside, Path::new("BIN.json"), "").unwrap();
        let p = in_shelf
            .shelf_problem(&scene, Path::new("BIN.json"), "")
            .unwrap();
        assert_eq!(p.field, "origin");
        let bad = BinJson {
            size: [0.0, 100.0, 50.0],
            ..inside
        };
        let e = Bin::from_json(&bad, Path::new("BIN.json"), "bin").unwrap_err();
        assert_eq!(e[0].field, "bin.size");
        assert!(
            bin()
                .shelf_problem(&scene, Path::new("BIN.json"), "")
                .is_none()
        );
    }

    #[test]
    fn the_column_goes_into_the_bin_and_fills_every_goal() {
        let scene = crate::testing::built(
            &[
                (1, [0.1, 0.1, 0.03], [0.08, 0.06, 0.06]),
                (2, [0.1, 0.1, 0.0902], [0.08, 0.06, 0.06]),
                (3, [0.22, 0.1, 0.025], [0.09, 0.07, 0.05]),
            ],
            160,
            120,
        );
        let plan = plan_pack(
            &scene,
            "column",
            &bin(),
            ClearPlanner::MultiStep,
            &GeometricPredictor::default(),
            &PlannerConfig::default(),
            &PackConfig::default(),
        )
        .unwrap();
        let actions: Vec<(Action, ObjectId)> =
            plan.steps.iter().map(|s| (s.action, s.object)).collect();
        assert_eq!(actions.len(), 9);
        // The top box comes out before the one it rests on; each is placed, then pushed.
        let first = |a: Action, o: ObjectId| actions.iter().position(|x| *x == (a, o)).unwrap();
        assert!(first(Action::Extract, 2) < first(Action::Extract, 1));
        for o in 1..=3 {
            assert!(first(Action::Extract, o) < first(Action::Place, o));
            assert_eq!(first(Action::Place, o) + 1, first(Action::Push, o));
        }
        // Later objects start away from the ones already in: the push is not empty.
        let last_place = plan.steps[7].pose.unwrap();
        let last_goal = plan.steps[8].pose.unwrap();
        assert!((last_place.center - last_goal.center).norm() > 0.003);
        assert!(crate::plan::check(&plan, &scene, Path::new("PLAN.json")).is_empty());
        let again = Plan::from_json(&plan.to_json(), Path::new("PLAN.json")).unwrap();
        assert_eq!(again.task, plan.task);
        let report = simulate(&scene, &plan, &SimulateOptions::default()).unwrap();
        let pack = report.pack.clone().unwrap();
        assert!(report.success, "{report:?}");
        assert_eq!((pack.filled, pack.goals), (3, 3));
        assert!(pack.unoccupied < 0.1, "{pack:?}");
    }

    #[test]
    fn a_pushed_box_slides_to_its_goal_and_a_toppled_one_lies_down() {
        let shelf = crate::scene::Shelf::default();
        let standing =
            OrientedBox::axis_aligned(Point3::new(0.3, 0.1, 0.0751), Vector3::new(0.04, 0.1, 0.15));
        let lying = OrientedBox::axis_aligned(
            Point3::new(0.06, 0.1, 0.0201),
            Vector3::new(0.06, 0.06, 0.04),
        );
        let mut twin = PhysicsTwin::new(
            &shelf,
            &[(1, standing), (2, lying)],
            &crate::sim::SimParams::default(),
        );
        twin.settle();
        let goal = Point3::new(0.09, 0.08, 0.02);
        assert!(twin.push(2, &goal, PUSH_SPEED));
        twin.settle();
        let b = twin.box_of(2).unwrap();
        assert!((b.center.xy() - goal.xy()).norm() < 0.003, "{b:?}");
        assert!(twin.topple(1, &Vector3::new(-1.0, 0.0, 0.0), PUSH_SPEED));
        twin.settle();
        let (lo, hi) = twin.box_of(1).unwrap().aabb();
        assert!(hi.z - lo.z < 0.06, "still standing: {lo:?} {hi:?}");
    }
}
