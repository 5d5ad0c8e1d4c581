//! Goods standing flush: one face that is the fronts of two boxes.
//!
//! Boxes whose fronts lie in one plane give region growing one smooth surface and depth shows
//! no seam between them. When the boxes differ in size, their fronts together are no
//! rectangle but a T, an L or a step, and where the rectangle around them is empty the camera
//! sees past their plane, to the wall or to goods further back. A face hidden in part by goods
//! in front also leaves part of its rectangle empty, but there the camera sees something nearer
//! than the plane. This step cuts a face in two where the cut explains open space, in the
//! spirit of paper 003's bounding-box decomposition (eqs. 1-2), done in the face's plane and
//! with hiding told apart from absence. A face is also cut where it is two fronts a few
//! millimetres out of line, or (when `crease_angle` asks) turned a few degrees against each
//! other: the sensor's noise lets region growing across such a step, and its smoothness across
//! such a crease, but each front is flat on its own.

use std::collections::BTreeMap;

use nalgebra::{Point2, Point3, Vector2, Vector3};
use rustc_hash::FxHashMap;

use super::organize::{NONE, Organized, four_neighbours};
pub use super::params::FlushParams;
use super::params::SegmentParams;
use super::plane::least_squares;
use crate::scene::{ON_EDGE, convex_hull, in_convex};

impl FlushParams {
    /// Rows and columns without a run of this many filled cells are no part of a box's
    /// rectangle, and notches are at least this many cells across.
    fn min_run(&self) -> usize {
        (self.min_part_side / self.cell).ceil() as usize / 2
    }

    fn min_side(&self) -> usize {
        (self.min_part_side / self.cell).ceil() as usize
    }
}

/// What a cell of a face's rectangle holds.
#[derive(Debug, Clone, Copy, Default)]
struct Cell {
    /// Pixels of the face that fall in it.
    filled: u32,
    /// Pixels whose line of sight crosses the plane here and ends behind it.
    open: u32,
    /// Pixels whose line of sight ends in front of the plane here, or on it off the face.
    hidden: u32,
    /// Sum of the face's pixels' heights above its plane, and of their squares.
    height: f64,
    height_squared: f64,
}

impl Cell {
    fn is_open(&self) -> bool {
        self.filled == 0 && self.open > 0 && self.hidden == 0
    }

    fn is_filled(&self) -> bool {
        self.filled > 0
    }

    /// Off the face, with something seen in front of the plane or on it (open pixels too or
    /// not): what lies behind is unknown.
    fn is_hidden(&self) -> bool {
        self.filled == 0 && self.hidden > 0
    }
}

/// A face's pixels laid on a grid in its plane, the grid's axes along its boxes' sides.
struct FaceGrid {
    nu: usize,
    nv: usize,
    cells: Vec<Cell>,
    /// Whether the open and hidden counts were taken: a face flat enough with room for a
    /// notch in its rectangle.
    notches_judged: bool,
    /// The cell of each of the face's pixels, in the order they were given.
    cell_of: Vec<usize>,
    rules: FlushParams,
}

/// A range of grid cells, `[u0, u1) x [v0, v1)`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Range {
    u0: usize,
    u1: usize,
    v0: usize,
    v1: usize,
}

impl Range {
    fn area(&self) -> usize {
        (self.u1 - self.u0) * (self.v1 - self.v0)
    }

    /// How many cells from the range a cell lies, 0 inside it.
    fn distance(&self, u: usize, v: usize) -> usize {
        let off = |x: usize, lo: usize, hi: usize| lo.saturating_sub(x) + x.saturating_sub(hi - 1);
        off(u, self.u0, self.u1).max(off(v, self.v0, self.v1))
    }
}

/// The `width` cells of `a` that end at the cut between it and `b` (cut across u, or across v),
/// and the `width` cells of `b` that start there; each no wider than its part.
fn beside_cut(a: Range, b: Range, across_u: bool, width: usize) -> (Range, Range) {
    if across_u {
        (
            Range {
                u0: a.u1.saturating_sub(width).max(a.u0),
                ..a
            },
            Range {
                u1: (b.u0 + width).min(b.u1),
                ..b
            },
        )
    } else {
        (
            Range {
                v0: a.v1.saturating_sub(width).max(a.v0),
                ..a
            },
            Range {
                v1: (b.v0 + width).min(b.v1),
                ..b
            },
        )
    }
}

/// How the two parts of a cut face meet along the seam, each part flat on its own.
#[derive(Debug, Clone, Copy)]
struct Seam {
    /// How far apart they lie: the lesser of the two planes' distance along the seam and the
    /// step in height between the strips just either side of it. A face whose edge band bends
    /// away tilts the plane of the part that holds it, but shows no step where the cut is.
    gap: f64,
    /// The angle between the two planes, radians.
    bend: f64,
    /// The share of the one plane's squared distances that a plane through each part takes
    /// away.
    gain: f64,
}

impl Seam {
    /// Whether the parts are two fronts: a step apart, or, as one box's face is flat, bent
    /// against each other; and much flatter each on its own than together.
    fn parts_two_fronts(&self, params: &SegmentParams) -> bool {
        let stepped = params.step_depth > 0.0 && self.gap >= f64::from(params.step_depth);
        let bent = params.crease_angle > 0.0 && self.bend >= f64::from(params.crease_angle);
        (stepped || bent) && self.gain >= params.flush.min_step_gain
    }
}

/// Least-squares sums of cell heights over cell positions, for the plane `h = a + b u + c v`
/// (u, v in cells) through part of a face.
#[derive(Debug, Clone, Copy, Default)]
struct HeightSums {
    normal: nalgebra::Matrix3<f64>,
    moment: Vector3<f64>,
    squares: f64,
    pixels: f64,
}

impl HeightSums {
    fn add(&mut self, other: &HeightSums) {
        self.normal += other.normal;
        self.moment += other.moment;
        self.squares += other.squares;
        self.pixels += other.pixels;
    }

    /// The plane's coefficients and the sum of squared heights left over it.
    fn fit(&self) -> Option<(Vector3<f64>, f64)> {
        let coefficients = self.normal.lu().solve(&self.moment)?;
        Some((
            coefficients,
            (self.squares - coefficients.dot(&self.moment)).max(0.0),
        ))
    }
}

impl FaceGrid {
    fn cell(&self, u: usize, v: usize) -> &Cell {
        &self.cells[v * self.nu + u]
    }

    /// The filled cells inside `range`, each with its position `(1, u, v)` (u, v at the cell's
    /// centre, in cells) for the plane fits.
    fn filled_cells(&self, range: Range) -> impl Iterator<Item = (Vector3<f64>, &Cell)> {
        (range.v0..range.v1)
            .flat_map(move |v| (range.u0..range.u1).map(move |u| (u, v)))
            .map(|(u, v)| {
                let position = Vector3::new(1.0, u as f64 + 0.5, v as f64 + 0.5);
                (position, self.cell(u, v))
            })
            .filter(|(_, cell)| cell.filled > 0)
    }

    fn height_sums(&self, range: Range) -> HeightSums {
        let mut sums = HeightSums::default();
        for (x, cell) in self.filled_cells(range) {
            let n = f64::from(cell.filled);
            sums.normal += n * x * x.transpose();
            sums.moment += x * cell.height;
            sums.squares += cell.height_squared;
            sums.pixels += n;
        }
        sums
    }

    /// How two parts that a cut splits `whole` into meet along their seam, when each is flat
    /// on its own: two fronts standing a few millimetres apart, or turned a few degrees
    /// against each other, are one face to region growing. None when either part has too few
    /// cells for a plane, is not flat on its own, or does not touch the other along the seam.
    fn step(&self, a: Range, b: Range, across_u: bool) -> Option<Seam> {
        let (sa, sb) = (self.height_sums(a), self.height_sums(b));
        let mut both = sa;
        both.add(&sb);
        let ((ca, ea), (cb, eb), (c, e)) = (sa.fit()?, sb.fit()?, both.fit()?);
        // Each front is flat on its own; a part that is not is a face and a piece of another
        // that region growing took across their rim, not a second front.
        let rms_limit = self.rules.max_step_part_rms;
        let flat = |sse: f64, s: &HeightSums| sse <= rms_limit * rms_limit * s.pixels;
        if e <= 0.0 || !flat(ea, &sa) || !flat(eb, &sb) {
            return None;
        }
        // Residual heights over the one plane in the strips either side of the cut.
        let (strip_a, strip_b) = beside_cut(a, b, across_u, self.rules.step_strip);
        let strips = [strip_a, strip_b].map(|strip| {
            self.filled_cells(strip)
                .fold((0.0, 0.0), |(sum, pixels), (x, cell)| {
                    let n = f64::from(cell.filled);
                    (sum + cell.height - n * c.dot(&x), pixels + n)
                })
        });
        // The two planes apart along the seam, the cells on either side of the cut.
        let (seam_a, seam_b) = beside_cut(a, b, across_u, 1);
        let seam = Range {
            u0: seam_a.u0,
            u1: seam_b.u1,
            v0: seam_a.v0,
            v1: seam_b.v1,
        };
        let (apart, seam_pixels) =
            self.filled_cells(seam)
                .fold((0.0, 0.0), |(sum, pixels), (x, cell)| {
                    let n = f64::from(cell.filled);
                    (sum + n * (ca - cb).dot(&x).abs(), pixels + n)
                });
        // Fronts standing side by side touch along the seam; parts with empty space between
        // them are a face that goods in front cut in two, which the occlusion step judged.
        let (mut touching, mut along) = (0usize, 0usize);
        let cells = |r: Range| {
            (r.v0..r.v1).flat_map(move |v| (r.u0..r.u1).map(move |u| self.cell(u, v).filled > 0))
        };
        for (x, y) in cells(seam_a).zip(cells(seam_b)) {
            along += usize::from(x || y);
            touching += usize::from(x && y);
        }
        if seam_pixels == 0.0
            || strips.iter().any(|s| s.1 == 0.0)
            || touching < self.rules.min_run()
            || 2 * touching < along
        {
            return None;
        }
        let jump = (strips[0].0 / strips[0].1 - strips[1].0 / strips[1].1).abs();
        // Each plane's normal in (u, v, height), with u and v in metres.
        let cell = self.rules.cell;
        let normal = |k: &Vector3<f64>| Vector3::new(-k.y / cell, -k.z / cell, 1.0).normalize();
        Some(Seam {
            gap: (apart / seam_pixels).min(jump),
            bend: normal(&ca).dot(&normal(&cb)).clamp(-1.0, 1.0).acos(),
            gain: 1.0 - (ea + eb) / e,
        })
    }

    /// The range around the filled cells inside `within`, leaving out rows and columns with
    /// no run of `min_run` of them: a few pixels of an edge, or noise, are no part of a box.
    /// None when nothing is left.
    fn tight(&self, within: Range, min_run: usize) -> Option<Range> {
        // The longest run of filled cells along each row and column: scattered cells of
        // another surface's edge make no run.
        let mut rows = vec![0usize; within.v1 - within.v0];
        let mut columns = vec![0usize; within.u1 - within.u0];
        let mut column_runs = vec![0usize; within.u1 - within.u0];
        for v in within.v0..within.v1 {
            let mut run = 0;
            for u in within.u0..within.u1 {
                let k = u - within.u0;
                if self.cell(u, v).filled > 0 {
                    run += 1;
                    column_runs[k] += 1;
                } else {
                    run = 0;
                    column_runs[k] = 0;
                }
                rows[v - within.v0] = rows[v - within.v0].max(run);
                columns[k] = columns[k].max(column_runs[k]);
            }
        }
        let span = |counts: &[usize]| {
            let first = counts.iter().position(|&n| n >= min_run)?;
            let last = counts.iter().rposition(|&n| n >= min_run)?;
            Some((first, last + 1))
        };
        let (u0, u1) = span(&columns)?;
        let (v0, v1) = span(&rows)?;
        Some(Range {
            u0: within.u0 + u0,
            u1: within.u0 + u1,
            v0: within.v0 + v0,
            v1: within.v0 + v1,
        })
    }

    /// The cells of a range that are `which`.
    fn count(&self, range: Range, which: fn(&Cell) -> bool) -> usize {
        let mut n = 0;
        for v in range.v0..range.v1 {
            for u in range.u0..range.u1 {
                n += usize::from(which(self.cell(u, v)));
            }
        }
        n
    }

    /// Open cells in the strips of `part` beside its rectangle `tight`, within `around` (the
    /// rectangle around both parts of a cut), that are notches: at least `min_side` cells
    /// across both ways, with more open cells than hidden ones and twice as many as filled.
    /// Thin strips along an edge are the edge's noise, not space between two boxes; hidden
    /// cells say nothing either way, and open space outside both parts is no notch of theirs.
    fn notches(&self, part: Range, tight: Range, around: Range, min_side: usize) -> usize {
        let strips = [
            Range {
                u1: tight.u0,
                ..part
            },
            Range {
                u0: tight.u1,
                ..part
            },
            Range {
                u0: tight.u0,
                u1: tight.u1,
                v1: tight.v0,
                ..part
            },
            Range {
                u0: tight.u0,
                u1: tight.u1,
                v0: tight.v1,
                ..part
            },
        ];
        strips
            .iter()
            .map(|s| Range {
                u0: s.u0.max(around.u0),
                u1: s.u1.min(around.u1),
                v0: s.v0.max(around.v0),
                v1: s.v1.min(around.v1),
            })
            .filter(|s| s.u1 >= s.u0 + min_side && s.v1 >= s.v0 + min_side)
            .map(|s| {
                let open = self.count(s, Cell::is_open);
                let notch = open >= 2 * self.count(s, Cell::is_filled)
                    && open >= self.count(s, Cell::is_hidden);
                if notch { open } else { 0 }
            })
            .sum()
    }

    /// The best cut of the filled cells inside `part` along one grid line: the two parts'
    /// ranges, if the cut explains enough open cells or parts two planes a step apart. A step
    /// is found where its seam lies, so a step cut goes before any notch cut.
    fn best_cut(&self, part: Range, params: &SegmentParams) -> Option<(Range, Range)> {
        let min_side = self.rules.min_side();
        let min_run = self.rules.min_run();
        let whole = self.tight(part, min_run)?;
        let filled_whole = self.count(whole, Cell::is_filled);
        let min_open = (f64::from(params.notch_share) * filled_whole as f64)
            .max(self.rules.min_notch_area / (self.rules.cell * self.rules.cell));
        let mut best: Option<((usize, std::cmp::Reverse<usize>), Range, Range)> = None;
        let mut best_step: Option<(f64, Range, Range)> = None;
        let mut consider = |a: Range, b: Range, across_u: bool| {
            let (Some(ta), Some(tb)) = (self.tight(a, min_run), self.tight(b, min_run)) else {
                return;
            };
            let big_enough = |r: &Range| r.u1 - r.u0 >= min_side && r.v1 - r.v0 >= min_side;
            if !big_enough(&ta) || !big_enough(&tb) {
                return;
            }
            if (params.step_depth > 0.0 || params.crease_angle > 0.0)
                && let Some(seam) = self.step(a, b, across_u)
                && seam.parts_two_fronts(params)
                && best_step.is_none_or(|(g, _, _)| seam.gain > g)
            {
                best_step = Some((seam.gain, a, b));
            }
            if !self.notches_judged {
                return;
            }
            // Open notches the two rectangles leave out are explained by the cut; open cells
            // inside either rectangle speak against it.
            let around = Range {
                u0: ta.u0.min(tb.u0),
                u1: ta.u1.max(tb.u1),
                v0: ta.v0.min(tb.v0),
                v1: ta.v1.max(tb.v1),
            };
            let explained =
                self.notches(a, ta, around, min_run) + self.notches(b, tb, around, min_run);
            let against = self.count(ta, Cell::is_open) + self.count(tb, Cell::is_open);
            let score = explained.saturating_sub(2 * against);
            // Of cuts that explain as much, the one whose rectangles cover least lies on the
            // seam (eq. 2's measure, in the plane); a filled cell neither covers counts
            // twice, as a cut a row off the seam leaves the row's end out.
            let uncovered =
                filled_whole - self.count(ta, Cell::is_filled) - self.count(tb, Cell::is_filled);
            let key = (
                score,
                std::cmp::Reverse(ta.area() + tb.area() + 2 * uncovered),
            );
            if (score as f64) >= min_open && best.is_none_or(|(k, _, _)| key > k) {
                best = Some((key, a, b));
            }
        };
        for cut in whole.u0 + min_side..whole.u1.saturating_sub(min_side - 1) {
            consider(Range { u1: cut, ..whole }, Range { u0: cut, ..whole }, true);
        }
        for cut in whole.v0 + min_side..whole.v1.saturating_sub(min_side - 1) {
            consider(
                Range { v1: cut, ..whole },
                Range { v0: cut, ..whole },
                false,
            );
        }
        best_step
            .map(|(_, a, b)| (a, b))
            .or(best.map(|(_, a, b)| (a, b)))
    }
}

impl FaceGrid {
    fn centre(&self, c: usize) -> Point2<f64> {
        Point2::new((c % self.nu) as f64 + 0.5, (c / self.nu) as f64 + 0.5)
    }

    /// The convex hull of some cells' centres.
    fn hull_of(&self, cells: impl Iterator<Item = usize>) -> Vec<Point2<f64>> {
        convex_hull(cells.map(|c| self.centre(c)).collect())
    }

    /// The face cut at its narrowest waist into two parts, as the part (0 or 1) of each
    /// filled cell: fronts of goods in one plane, one of them leaning, which touch at a corner
    /// or along a short stretch. Their fronts make no L or T along one grid, but each is
    /// convex, as any box's face is, and their union is not: its convex hull holds open
    /// space, where the camera sees past the plane, that neither part's hull holds. The
    /// parts are what the face falls into when worn away from its edge by up to half of
    /// `waist_width`, grown back over the face; the cut must explain as much open space as a
    /// notch cut.
    fn waist_cut(&self, params: &SegmentParams) -> Option<Vec<u8>> {
        let wear = (f64::from(params.waist_width) / (2.0 * self.rules.cell)).round() as usize;
        if !self.notches_judged || wear == 0 {
            return None;
        }
        let (nu, nv) = (self.nu, self.nv);
        let filled: Vec<bool> = self.cells.iter().map(|c| c.filled > 0).collect();
        let filled_count = filled.iter().filter(|&&f| f).count();
        let open: Vec<Point2<f64>> = (0..self.cells.len())
            .filter(|&c| self.cells[c].is_open())
            .map(|c| self.centre(c))
            .collect();
        let whole = self.hull_of((0..filled.len()).filter(|&c| filled[c]));
        let open_inside = |hull: &[Point2<f64>]| -> Vec<bool> {
            open.iter().map(|p| in_convex(hull, p, ON_EDGE)).collect()
        };
        let in_whole = open_inside(&whole);
        let open_in_whole = in_whole.iter().filter(|&&x| x).count();
        let min_open = (f64::from(params.notch_share) * filled_count as f64)
            .max(self.rules.min_notch_area / (self.rules.cell * self.rules.cell));
        if (open_in_whole as f64) < min_open {
            return None;
        }
        let min_side = self.rules.min_side();
        let mut core = filled.clone();
        for _ in 0..wear {
            core = (0..core.len())
                .map(|c| {
                    let (u, v) = (c % nu, c / nu);
                    core[c]
                        && u > 0
                        && v > 0
                        && u + 1 < nu
                        && v + 1 < nv
                        && four_neighbours(c, nu, nv).all(|j| core[j])
                })
                .collect();
            // The worn face's pieces, largest first.
            let mut piece = vec![usize::MAX; core.len()];
            let mut sizes: Vec<usize> = Vec::new();
            for start in 0..core.len() {
                if !core[start] || piece[start] != usize::MAX {
                    continue;
                }
                let id = sizes.len();
                piece[start] = id;
                let (mut stack, mut size) = (vec![start], 0);
                while let Some(c) = stack.pop() {
                    size += 1;
                    for j in four_neighbours(c, nu, nv) {
                        if core[j] && piece[j] == usize::MAX {
                            piece[j] = id;
                            stack.push(j);
                        }
                    }
                }
                sizes.push(size);
            }
            if sizes.len() < 2 {
                continue;
            }
            let mut order: Vec<usize> = (0..sizes.len()).collect();
            order.sort_by_key(|&k| std::cmp::Reverse(sizes[k]));
            let (first, second) = (order[0], order[1]);
            // Grown back over the face from the two largest pieces, a breadth-first layer at a
            // time; what neither reaches goes to the nearer piece's centre.
            let mut part = vec![u8::MAX; core.len()];
            let mut frontier: Vec<usize> = Vec::new();
            for c in 0..core.len() {
                if piece[c] == first || piece[c] == second {
                    part[c] = u8::from(piece[c] == second);
                    frontier.push(c);
                }
            }
            while !frontier.is_empty() {
                let mut next = Vec::new();
                for &c in &frontier {
                    for j in four_neighbours(c, nu, nv) {
                        if filled[j] && part[j] == u8::MAX {
                            part[j] = part[c];
                            next.push(j);
                        }
                    }
                }
                frontier = next;
            }
            let centroid = |k: u8| {
                let (sum, n) = (0..part.len()).filter(|&c| part[c] == k).fold(
                    (Vector2::zeros(), 0.0),
                    |(sum, n): (Vector2<f64>, f64), c| (sum + self.centre(c).coords, n + 1.0),
                );
                sum / n.max(1.0)
            };
            let centres = [centroid(0), centroid(1)];
            for c in 0..part.len() {
                if filled[c] && part[c] == u8::MAX {
                    let p = self.centre(c).coords;
                    part[c] = u8::from((p - centres[1]).norm() < (p - centres[0]).norm());
                }
            }
            let counts = [0, 1].map(|k| part.iter().filter(|&&x| x == k).count());
            if counts.iter().any(|&n| n < min_side * min_side) {
                return None;
            }
            let hulls = [0u8, 1].map(|k| self.hull_of((0..part.len()).filter(|&c| part[c] == k)));
            // Each part is a box's front, no narrower than any part of a notch cut.
            let narrow = hulls.iter().any(|hull| {
                let u = rectangle_axis(hull);
                let v = Vector2::new(-u.y, u.x);
                let extent = |d: Vector2<f64>| {
                    let (lo, hi) = hull.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
                        (lo.min(p.coords.dot(&d)), hi.max(p.coords.dot(&d)))
                    });
                    hi - lo + 1.0
                };
                extent(u).min(extent(v)) < min_side as f64
            });
            if narrow {
                return None;
            }
            let inside = hulls.each_ref().map(|h| open_inside(h));
            let against: usize = inside.iter().flatten().filter(|&&x| x).count();
            let explained = (0..open.len())
                .filter(|&k| in_whole[k] && !inside[0][k] && !inside[1][k])
                .count();
            let score = explained.saturating_sub(2 * against);
            return ((score as f64) >= min_open).then_some(part);
        }
        None
    }
}

/// The least-squares plane of some pixels' points: their mean, the unit normal facing `eye`,
/// and the RMS distance from it.
fn facing_plane(
    pixels: &[usize],
    frame: &Organized,
    eye: &Point3<f64>,
) -> Option<(Point3<f64>, Vector3<f64>, f64)> {
    let fit = least_squares(pixels.iter().map(|&i| frame.points[i]))?;
    let normal = if fit.normal.dot(&(eye - fit.mean)) < 0.0 {
        -fit.normal
    } else {
        fit.normal
    };
    Some((fit.mean, normal, fit.rms))
}

/// The direction of a side of the smallest rectangle around a convex polygon: one of its
/// sides lies along an edge of the polygon.
fn rectangle_axis(hull: &[Point2<f64>]) -> Vector2<f64> {
    let mut best = (f64::INFINITY, Vector2::x());
    for i in 0..hull.len() {
        let edge = hull[(i + 1) % hull.len()] - hull[i];
        let Some(u) = edge.try_normalize(1e-12) else {
            continue;
        };
        let v = Vector2::new(-u.y, u.x);
        let (mut lo, mut hi) = (
            Vector2::repeat(f64::INFINITY),
            Vector2::repeat(f64::NEG_INFINITY),
        );
        for p in hull {
            let q = Vector2::new(p.coords.dot(&u), p.coords.dot(&v));
            lo = lo.inf(&q);
            hi = hi.sup(&q);
        }
        let area = (hi - lo).product();
        if area < best.0 {
            best = (area, u);
        }
    }
    best.1
}

/// The axes a face's grid is laid along: those of the boxes whose fronts make up the face.
/// For one box's front that is a side of the smallest rectangle around the face. For an L or
/// a T of fronts turned alike, that rectangle can lie along the edge that bridges the notch,
/// and then most of the outline runs along other axes, which are taken instead.
fn grid_axis(hull: &[Point2<f64>], rules: &FlushParams) -> Vector2<f64> {
    // Directions are compared four times over, so that sides square to each other agree.
    let edges: Vec<(f64, f64)> = (0..hull.len())
        .filter_map(|i| {
            let edge = hull[(i + 1) % hull.len()] - hull[i];
            let length = edge.norm();
            (length > 1e-12).then(|| (4.0 * edge.y.atan2(edge.x), length))
        })
        .collect();
    // The length of outline along an axis, and the axis those sides run along on average.
    let along = |angle: f64| {
        let (mut sum, mut aligned) = (Vector2::zeros(), 0.0);
        for &(other, length) in &edges {
            if (other - angle).cos() >= (4.0 * rules.outline_aligned).cos() {
                sum += Vector2::new(other.cos(), other.sin()) * length;
                aligned += length;
            }
        }
        (aligned, sum.y.atan2(sum.x) / 4.0)
    };
    let rectangle = rectangle_axis(hull);
    let (rectangle_aligned, _) = along(4.0 * rectangle.y.atan2(rectangle.x));
    let (outline_aligned, outline) =
        edges
            .iter()
            .map(|&(angle, _)| along(angle))
            .fold(
                (0.0, 0.0),
                |best, next| if next.0 > best.0 { next } else { best },
            );
    if outline_aligned > rules.outline_gain * rectangle_aligned {
        Vector2::new(outline.cos(), outline.sin())
    } else {
        rectangle
    }
}

/// Lays one face on a grid in its plane and marks what the camera sees in the rest of its
/// rectangle. None when the face is too small or not flat.
fn face_grid(
    pixels: &[usize],
    frame: &Organized,
    in_face: &dyn Fn(usize) -> bool,
    params: &SegmentParams,
) -> Option<FaceGrid> {
    let rules = params.flush;
    if pixels.len() < rules.min_face_pixels {
        return None;
    }
    let eye = frame.eye.cast::<f64>();
    let (centroid, normal, rms) = facing_plane(pixels, frame, &eye)?;
    if rms > rules.max_step_face_rms {
        return None;
    }
    let points: Vec<Point3<f64>> = pixels.iter().map(|&i| frame.points[i].cast()).collect();
    let e1 = normal
        .cross(&Vector3::z())
        .try_normalize(1e-6)
        .unwrap_or_else(|| normal.cross(&Vector3::x()).normalize());
    let e2 = normal.cross(&e1);
    let flat: Vec<Point2<f64>> = points
        .iter()
        .map(|p| Point2::new((p - centroid).dot(&e1), (p - centroid).dot(&e2)))
        .collect();
    let axis = grid_axis(&convex_hull(flat), &rules);
    let (u_dir, v_dir) = (e1 * axis.x + e2 * axis.y, e1 * -axis.y + e2 * axis.x);
    let to_grid =
        |p: &Point3<f64>| Vector2::new((p - centroid).dot(&u_dir), (p - centroid).dot(&v_dir));
    let grid_points: Vec<Vector2<f64>> = points.iter().map(to_grid).collect();
    let lo = grid_points
        .iter()
        .fold(Vector2::repeat(f64::INFINITY), |a, p| a.inf(p));
    let hi = grid_points
        .iter()
        .fold(Vector2::repeat(f64::NEG_INFINITY), |a, p| a.sup(p));
    let nu = ((hi.x - lo.x) / rules.cell).floor() as usize + 1;
    let nv = ((hi.y - lo.y) / rules.cell).floor() as usize + 1;
    let index = |q: &Vector2<f64>| -> Option<usize> {
        let (u, v) = ((q.x - lo.x) / rules.cell, (q.y - lo.y) / rules.cell);
        (u >= 0.0 && v >= 0.0 && (u as usize) < nu && (v as usize) < nv)
            .then(|| v as usize * nu + u as usize)
    };
    let mut cells = vec![Cell::default(); nu * nv];
    let cell_of: Vec<usize> = grid_points
        .iter()
        .map(|q| index(q).expect("the grid spans the face"))
        .collect();
    for (&c, p) in cell_of.iter().zip(&points) {
        let height = normal.dot(&(p - centroid));
        cells[c].filled += 1;
        cells[c].height += height;
        cells[c].height_squared += height * height;
    }
    let mut grid = FaceGrid {
        nu,
        nv,
        cells,
        notches_judged: false,
        cell_of,
        rules,
    };
    // A face that fills nearly all of its rectangle has too little room for a notch, and a
    // notch beside a face bent past `max_face_rms` says little: most faces are judged for steps
    // alone, without the costlier look around them.
    let whole = grid.tight(
        Range {
            u0: 0,
            u1: nu,
            v0: 0,
            v1: nv,
        },
        rules.min_run(),
    )?;
    let filled = grid.count(whole, Cell::is_filled) as f64;
    let room = whole.area() as f64 - filled;
    if rms > rules.max_face_rms
        || params.notch_share <= 0.0
        || room < f64::from(params.notch_share) * filled
        || room * rules.cell * rules.cell < rules.min_notch_area
    {
        return Some(grid);
    }
    grid.notches_judged = true;
    // The rest of the rectangle is looked for around the face's image box: a rectangle turned
    // in the image reaches past it, by at most half its size on each side.
    let (w, h) = (frame.width, frame.height);
    let (mut x0, mut x1, mut y0, mut y1) = (w, 0, h, 0);
    for &i in pixels {
        let (x, y) = (i % w, i / w);
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    let (mx, my) = ((x1 - x0) / 2, (y1 - y0) / 2);
    let depth = f64::from(params.notch_depth);
    for y in y0.saturating_sub(my)..(y1 + my + 1).min(h) {
        for x in x0.saturating_sub(mx)..(x1 + mx + 1).min(w) {
            let i = y * w + x;
            if in_face(i) {
                continue;
            }
            if !frame.valid(i) {
                // Under a range limit, no return where the line of sight meets the plane well
                // short of the limit means nothing stood there: the plane's surface would have
                // returned. (A face too dark to return is the face's own hole, which lies
                // inside its parts' rectangles and explains no cut.)
                let Some(limit) = frame.range_limit else {
                    continue;
                };
                let ray =
                    (frame.unproject.point(x as f32, y as f32, 1.0) - frame.eye).cast::<f64>();
                let along = normal.dot(&ray);
                if along.abs() < 1e-9 {
                    continue;
                }
                let t = normal.dot(&(centroid - eye)) / along;
                if t > 0.0
                    && t < f64::from(limit) - depth
                    && let Some(c) = index(&to_grid(&(eye + ray * t)))
                {
                    grid.cells[c].open += 1;
                }
                continue;
            }
            let p = frame.points[i].cast::<f64>();
            let ray = p - eye;
            let along = normal.dot(&ray);
            if along.abs() < 1e-9 {
                continue;
            }
            let hit = eye + ray * (normal.dot(&(centroid - eye)) / along);
            let Some(c) = index(&to_grid(&hit)) else {
                continue;
            };
            let height = normal.dot(&(p - centroid));
            if height < -depth {
                grid.cells[c].open += 1;
            } else {
                grid.cells[c].hidden += 1;
            }
        }
    }
    Some(grid)
}

/// The rectangles of the parts a face's grid is cut into; one part when nothing is cut.
fn cut_face(grid: &FaceGrid, params: &SegmentParams) -> Vec<Range> {
    let all = Range {
        u0: 0,
        u1: grid.nu,
        v0: 0,
        v1: grid.nv,
    };
    let mut todo = vec![(all, 0usize)];
    let mut parts = Vec::new();
    while let Some((part, depth)) = todo.pop() {
        match (depth < params.flush.max_cuts)
            .then(|| grid.best_cut(part, params))
            .flatten()
        {
            Some((a, b)) => {
                todo.push((a, depth + 1));
                todo.push((b, depth + 1));
            }
            // A pixel goes to the part whose rectangle is nearest, not to the side of the cut
            // its cell is on: cells along the seam hold some of each box.
            None => parts.extend(grid.tight(part, params.flush.min_run())),
        }
    }
    parts
}

/// Cuts objects whose faces are the fronts of boxes standing flush into one object per box.
/// `faces` gives each pixel's planar patch; coplanar patches of one object are judged together,
/// as a face cut in two by goods in front is one face. Returns the labels of each cut object's
/// parts.
pub(super) fn split_flush_faces(
    labels: &mut [u32],
    faces: &[u32],
    frame: &Organized,
    params: &SegmentParams,
) -> Vec<Vec<u32>> {
    let mut cut_parts = Vec::new();
    if params.notch_share <= 0.0 && params.step_depth <= 0.0 && params.crease_angle <= 0.0 {
        return cut_parts;
    }
    let (w, h) = (frame.width, frame.height);
    // Pixels of each patch within each object. Neighbours along a row mostly share their
    // patch, so the last one found is tried first.
    let mut lists: Vec<((u32, u32), Vec<usize>)> = Vec::new();
    let mut index: FxHashMap<(u32, u32), usize> = FxHashMap::default();
    let mut last: Option<((u32, u32), usize)> = None;
    for i in 0..labels.len() {
        if labels[i] == NONE || faces[i] == NONE || !frame.valid(i) {
            continue;
        }
        let key = (labels[i], faces[i]);
        let k = match last {
            Some((l, k)) if l == key => k,
            _ => *index.entry(key).or_insert_with(|| {
                lists.push((key, Vec::new()));
                lists.len() - 1
            }),
        };
        lists[k].1.push(i);
        last = Some((key, k));
    }
    let patches: BTreeMap<(u32, u32), Vec<usize>> = lists.into_iter().collect();
    let mut next_label = labels
        .iter()
        .filter(|&&l| l != NONE)
        .max()
        .map_or(0, |&l| l + 1);
    let eye = frame.eye.cast::<f64>();
    let cos_parallel = f64::from(params.occluded_angle).cos();
    let objects: Vec<u32> = {
        let mut o: Vec<u32> = patches.keys().map(|&(l, _)| l).collect();
        o.dedup();
        o
    };
    for object in objects {
        // Group the object's patches by plane, largest first.
        let mut mine: Vec<(u32, &Vec<usize>)> = patches
            .range((object, 0)..=(object, u32::MAX))
            .map(|(&(_, f), px)| (f, px))
            .collect();
        mine.sort_by_key(|(_, px)| std::cmp::Reverse(px.len()));
        let mut groups: Vec<(Point3<f64>, Vector3<f64>, Vec<u32>)> = Vec::new();
        for (face, px) in &mine {
            if px.len() < params.flush.min_patch_pixels {
                continue;
            }
            let Some((c, n, _)) = facing_plane(px, frame, &eye) else {
                continue;
            };
            match groups.iter_mut().find(|(gc, gn, _)| {
                gn.dot(&n) >= cos_parallel
                    && gn.dot(&(c - gc)).abs() <= f64::from(params.occluded_distance)
            }) {
                Some(g) => g.2.push(*face),
                None => groups.push((c, n, vec![*face])),
            }
        }
        for (_, _, group) in groups {
            let pixels: Vec<usize> = group
                .iter()
                .flat_map(|f| patches[&(object, *f)].iter().copied())
                .collect();
            let in_face = |i: usize| labels[i] == object && group.contains(&faces[i]);
            let Some(grid) = face_grid(&pixels, frame, &in_face, params) else {
                continue;
            };
            let parts = cut_face(&grid, params);
            // Each of the group's pixels goes to the part whose rectangle is nearest its cell,
            // or to its cell's side of a waist.
            let part_of: Vec<usize> = if parts.len() >= 2 {
                grid.cell_of
                    .iter()
                    .map(|&c| {
                        let (u, v) = (c % grid.nu, c / grid.nu);
                        (0..parts.len())
                            .min_by_key(|&k| parts[k].distance(u, v))
                            .expect("a cut face has parts")
                    })
                    .collect()
            } else if let Some(side) = grid.waist_cut(params) {
                grid.cell_of.iter().map(|&c| usize::from(side[c])).collect()
            } else {
                continue;
            };
            let part_count = part_of.iter().max().map_or(0, |&k| k + 1);
            // The first part keeps the object's label.
            let part_labels: Vec<u32> = (0..part_count)
                .map(|k| {
                    if k == 0 {
                        object
                    } else {
                        next_label += 1;
                        next_label - 1
                    }
                })
                .collect();
            for (&i, &k) in pixels.iter().zip(&part_of) {
                labels[i] = part_labels[k];
            }
            reassign_other_faces(labels, faces, object, &part_labels, &group, w, h);
            cut_parts.push(part_labels);
            // One cut per object: its other groups were judged with the object whole.
            break;
        }
    }
    cut_parts
}

/// After a face of `object` was cut, gives each of its other patches to the part it borders
/// most, passing on through patches that border no part directly.
fn reassign_other_faces(
    labels: &mut [u32],
    faces: &[u32],
    object: u32,
    part_labels: &[u32],
    cut_group: &[u32],
    w: usize,
    h: usize,
) {
    // Patches waiting for a part vote for none.
    const WAITING: u32 = NONE - 1;
    let mut others: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for i in 0..labels.len() {
        if labels[i] == object && !cut_group.contains(&faces[i]) {
            others.entry(faces[i]).or_default().push(i);
            labels[i] = WAITING;
        }
    }
    // The patch with the longest border to a part goes first, so that a face reaches its box
    // through the edge band between them before a shorter border elsewhere claims it.
    loop {
        let mut best: Option<(usize, u32, usize)> = None;
        for (face, px) in &others {
            if labels[px[0]] != WAITING {
                continue;
            }
            let mut votes = vec![0usize; part_labels.len()];
            for &i in px {
                for j in four_neighbours(i, w, h) {
                    if let Some(k) = part_labels.iter().position(|&l| l == labels[j]) {
                        votes[k] += usize::from(faces[j] != *face);
                    }
                }
            }
            let (k, &n) = votes
                .iter()
                .enumerate()
                .max_by_key(|(_, n)| **n)
                .expect("a face is cut into parts");
            if n > 0 && best.is_none_or(|(m, _, _)| n > m) {
                best = Some((n, *face, k));
            }
        }
        let Some((_, face, k)) = best else {
            break;
        };
        for &i in &others[&face] {
            labels[i] = part_labels[k];
        }
    }
    // What borders no part stays with the object.
    for l in labels.iter_mut().filter(|l| **l == WAITING) {
        *l = object;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The angle of an axis in degrees, taken modulo a right angle.
    fn square_angle(axis: Vector2<f64>) -> f64 {
        axis.y.atan2(axis.x).to_degrees().rem_euclid(90.0)
    }

    #[test]
    fn a_grid_lies_along_two_boxes_turned_alike_with_a_corner_hidden() {
        // A 70 mm cube flush with the top of a 60 x 120 mm front beside it, both turned 34
        // degrees in their plane. Goods in front hide the tall front's far corner along a
        // line at 45 degrees to both, so the smallest rectangle around what is seen lies along
        // that line.
        let (turn_c, turn_s) = (34f64.to_radians().cos(), 34f64.to_radians().sin());
        let hidden_normal = Vector2::new(1.0, 1.0).normalize();
        let mut points = Vec::new();
        for (x0, x1, y0, y1) in [(0.0, 0.07, 0.05, 0.12), (0.07, 0.13, 0.0, 0.12)] {
            for i in 0..=30 {
                for j in 0..=50 {
                    let x = x0 + (x1 - x0) * f64::from(i) / 30.0;
                    let y = y0 + (y1 - y0) * f64::from(j) / 50.0;
                    if hidden_normal.dot(&Vector2::new(x, y)) <= 0.117 {
                        points.push(Point2::new(
                            x * turn_c - y * turn_s,
                            x * turn_s + y * turn_c,
                        ));
                    }
                }
            }
        }
        let hull = convex_hull(points);
        let off_by = |axis| {
            let d = (square_angle(axis) - 34.0).abs();
            d.min(90.0 - d)
        };
        assert!(
            off_by(rectangle_axis(&hull)) > 5.0,
            "the rectangle is turned"
        );
        assert!(
            off_by(grid_axis(&hull, &FlushParams::default())) < 1.0,
            "{}",
            square_angle(grid_axis(&hull, &FlushParams::default()))
        );
    }

    #[test]
    fn a_grid_lies_along_the_smallest_rectangle_around_one_box() {
        let (c, s) = (20f64.to_radians().cos(), 20f64.to_radians().sin());
        let corners = [(0.0, 0.0), (0.09, 0.0), (0.09, 0.035), (0.0, 0.035)];
        let hull = convex_hull(
            corners
                .iter()
                .map(|&(x, y)| Point2::new(x * c - y * s, x * s + y * c))
                .collect(),
        );
        assert!((square_angle(grid_axis(&hull, &FlushParams::default())) - 20.0).abs() < 1e-6);
    }

    #[test]
    fn scattered_cells_beside_a_face_are_no_part_of_its_rectangle() {
        // A 10 x 10 block of filled cells; two columns beyond it hold five cells each, one
        // column scattered (another surface's edge) and one a run (a box's narrow side).
        let (nu, nv) = (14, 10);
        let mut cells = vec![Cell::default(); nu * nv];
        let mut fill = |u: usize, v: usize| cells[v * nu + u].filled = 1;
        for v in 0..10 {
            for u in 0..10 {
                fill(u, v);
            }
        }
        for v in [0, 2, 4, 6, 8] {
            fill(13, v);
        }
        let grid = |cells: Vec<Cell>| FaceGrid {
            nu,
            nv,
            cells,
            notches_judged: false,
            cell_of: Vec::new(),
            rules: FlushParams::default(),
        };
        let all = Range {
            u0: 0,
            u1: nu,
            v0: 0,
            v1: nv,
        };
        let scattered = grid(cells.clone()).tight(all, FlushParams::default().min_run());
        assert_eq!(scattered.map(|r| r.u1), Some(10));
        for v in 2..7 {
            cells[v * nu + 12].filled = 1;
        }
        assert_eq!(
            grid(cells)
                .tight(all, FlushParams::default().min_run())
                .map(|r| r.u1),
            Some(13)
        );
    }
}
