//! A small 3D view of the oriented boxes in the shelf, drawn with egui's painter: an orbit
//! camera (drag to turn, scroll to zoom), faces sorted back to front.

use cairn_core::scene::{ObjectId, OrientedBox, Scene};
use eframe::egui::{self, Color32, Pos2, Sense, Shape, Stroke, pos2};
use nalgebra::{Point3, Vector3};

use super::colours;

pub struct Orbit {
    /// Turn about the vertical, radians; 0 looks into the shelf from the front.
    pub yaw: f32,
    /// Elevation, radians.
    pub pitch: f32,
    /// Distance from the shelf's centre, metres.
    pub distance: f32,
}

impl Default for Orbit {
    fn default() -> Self {
        Self {
            yaw: -0.5,
            pitch: 0.45,
            distance: 0.9,
        }
    }
}

impl Orbit {
    /// Camera position and its right/up/forward axes, in the world frame.
    fn frame(&self, target: Point3<f64>) -> (Point3<f64>, [Vector3<f64>; 3]) {
        let (yaw, pitch) = (f64::from(self.yaw), f64::from(self.pitch));
        // From the target towards the camera: in front of the shelf is -y.
        let back = Vector3::new(
            yaw.sin() * pitch.cos(),
            -yaw.cos() * pitch.cos(),
            pitch.sin(),
        );
        let eye = target + back * f64::from(self.distance);
        let forward = -back;
        let right = forward.cross(&Vector3::z()).normalize();
        let up = right.cross(&forward);
        (eye, [right, up, forward])
    }
}

/// Projects world points to the view rectangle with a pinhole of 50 degrees' field of view.
struct Projector {
    eye: Point3<f64>,
    axes: [Vector3<f64>; 3],
    centre: Pos2,
    focal: f32,
}

impl Projector {
    /// Screen position and depth along the view, or `None` behind the camera.
    fn project(&self, p: &Point3<f64>) -> Option<(Pos2, f64)> {
        let d = p - self.eye;
        let z = d.dot(&self.axes[2]);
        if z <= 0.01 {
            return None;
        }
        let x = d.dot(&self.axes[0]) / z;
        let y = d.dot(&self.axes[1]) / z;
        Some((
            pos2(
                self.centre.x + self.focal * x as f32,
                self.centre.y - self.focal * y as f32,
            ),
            z,
        ))
    }
}

/// Corner indices of a box's six faces (corners as `OrientedBox::corners` orders them: bit 0 is
/// x, bit 1 y, bit 2 z).
const FACES: [[usize; 4]; 6] = [
    [0, 1, 3, 2],
    [4, 5, 7, 6],
    [0, 1, 5, 4],
    [2, 3, 7, 6],
    [0, 2, 6, 4],
    [1, 3, 7, 5],
];

fn shade(c: Color32, k: f32) -> Color32 {
    Color32::from_rgb(
        (f32::from(c.r()) * k) as u8,
        (f32::from(c.g()) * k) as u8,
        (f32::from(c.b()) * k) as u8,
    )
}

pub fn ui(
    orbit: &mut Orbit,
    ui: &mut egui::Ui,
    scene: &Scene,
    selection: Option<ObjectId>,
    height: f32,
) {
    let size = egui::vec2(ui.available_width(), height.max(120.0));
    let (rect, response) = ui.allocate_exact_size(size, Sense::drag());
    if response.dragged() {
        let d = response.drag_delta();
        orbit.yaw += d.x * 0.01;
        orbit.pitch = (orbit.pitch + d.y * 0.01).clamp(-0.2, 1.5);
    }
    if response.hovered() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        orbit.distance = (orbit.distance * (-scroll * 0.002).exp()).clamp(0.3, 4.0);
    }
    let shelf = &scene.shelf;
    let target = Point3::new(shelf.width / 2.0, shelf.depth / 2.0, shelf.height / 2.0);
    let (eye, axes) = orbit.frame(target);
    let projector = Projector {
        eye,
        axes,
        centre: rect.center(),
        focal: rect.height().min(rect.width()) / (2.0 * (25f32).to_radians().tan()),
    };
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 0.0, Color32::from_gray(30));
    // The shelf as a wireframe: floor, back wall, sides and top.
    let shelf_box =
        OrientedBox::axis_aligned(target, Vector3::new(shelf.width, shelf.depth, shelf.height));
    let c = shelf_box.corners();
    let edges = [
        (0, 1),
        (2, 3),
        (4, 5),
        (6, 7),
        (0, 2),
        (1, 3),
        (4, 6),
        (5, 7),
        (2, 6),
        (3, 7),
    ];
    for (a, b) in edges {
        if let (Some((p, _)), Some((q, _))) = (projector.project(&c[a]), projector.project(&c[b])) {
            painter.line_segment([p, q], Stroke::new(1.0, Color32::from_gray(140)));
        }
    }
    // Faces of every box, farthest first.
    let mut faces: Vec<(f64, Vec<Pos2>, Color32)> = Vec::new();
    let light = Vector3::new(0.3, -0.5, 0.8).normalize();
    for (id, b) in scene.boxes() {
        let corners = b.corners();
        let base = colours::object(id);
        for face in FACES {
            let pts: Option<Vec<(Pos2, f64)>> = face
                .iter()
                .map(|&k| projector.project(&corners[k]))
                .collect();
            let Some(pts) = pts else { continue };
            let centre = face
                .iter()
                .fold(Vector3::zeros(), |s, &k| s + corners[k].coords)
                / 4.0;
            let normal = (centre - b.center.coords).normalize();
            // Back faces are hidden by the front ones; skip them.
            if normal.dot(&(Point3::from(centre) - eye)) > 0.0 {
                continue;
            }
            let k = 0.45 + 0.55 * normal.dot(&light).max(0.0) as f32;
            let depth = pts.iter().map(|p| p.1).sum::<f64>() / 4.0;
            let colour = if selection == Some(id) {
                shade(Color32::WHITE, k)
            } else {
                shade(base, k)
            };
            faces.push((depth, pts.into_iter().map(|p| p.0).collect(), colour));
        }
    }
    faces.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (_, pts, colour) in faces {
        painter.add(Shape::convex_polygon(
            pts,
            colour,
            Stroke::new(0.5, Color32::from_black_alpha(120)),
        ));
    }
    painter.text(
        rect.left_top() + egui::vec2(6.0, 4.0),
        egui::Align2::LEFT_TOP,
        "drag to turn, scroll to zoom",
        egui::FontId::proportional(11.0),
        Color32::from_gray(180),
    );
}
