//! The scene view: the depth or colour image with zoom and pan, and every overlay drawn over it
//! from the data of the state on screen (masks, 2D boxes, the collapse heatmap of the selected
//! target, the support graph, placement candidates, the grasp order and the plan's grasps).

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

use cairn_core::grasp::{self, Gripper};
use cairn_core::plan::replenish::{Candidate, candidates};
use cairn_core::plan::{Action, Plan};
use cairn_core::scene::{ObjectId, Scene};
use cairn_core::support::Analysis;
use eframe::egui::{
    self, Align2, Color32, FontId, Pos2, Rect, Sense, Stroke, StrokeKind, TextureHandle,
    TextureOptions, Vec2, pos2, vec2,
};
use nalgebra::Point3;

use super::Settings;
use super::colours;
use super::document::State;

/// What the view draws this frame.
pub struct Input<'a> {
    pub state: &'a State,
    pub analysis: Option<&'a Analysis>,
    pub settings: &'a Settings,
    pub selection: Option<ObjectId>,
    pub plan: Option<&'a Plan>,
    /// Ground-truth relations being annotated, drawn in their own colour.
    pub annotations: Option<&'a [(ObjectId, ObjectId)]>,
    pub pending_supporter: Option<ObjectId>,
    /// The line or outline a correction is being drawn as, image pixels.
    pub sketch: Option<&'a [[f64; 2]]>,
}

pub struct Output {
    /// The object clicked this frame.
    pub clicked: Option<ObjectId>,
    /// Where in the image the click was (pixels), on an object or not.
    pub clicked_pixel: Option<(f32, f32)>,
}

/// Colour of a correction being drawn.
const SKETCH: Color32 = Color32::from_rgb(255, 220, 0);

/// Per-state facts the overlays need, computed once per state.
struct Derived {
    centroids: BTreeMap<ObjectId, (f32, f32)>,
    depth_range: (f32, f32),
}

impl Derived {
    fn of(scene: &Scene) -> Self {
        Derived {
            centroids: cairn_core::scene::mask_centroids(&scene.masks)
                .into_iter()
                .map(|(id, (x, y))| (id, (x as f32, y as f32)))
                .collect(),
            depth_range: colours::depth_range(scene),
        }
    }
}

/// Colour of ground-truth annotations.
pub const ANNOTATION: Color32 = Color32::from_rgb(230, 60, 230);
const SUPPORT: Color32 = Color32::from_rgb(40, 200, 240);

#[derive(Default)]
pub struct SceneView {
    pub zoom: f32,
    pub pan: Vec2,
    textures: HashMap<String, TextureHandle>,
    derived: HashMap<u64, Arc<Derived>>,
}

/// Maps image pixels to the screen and back.
#[derive(Clone, Copy)]
struct Mapping {
    image: Rect,
    scale: f32,
}

impl Mapping {
    fn to_screen(self, x: f32, y: f32) -> Pos2 {
        // Pixel centres sit at integer coordinates.
        self.image.min + vec2((x + 0.5) * self.scale, (y + 0.5) * self.scale)
    }

    fn to_pixel(self, p: Pos2) -> (f32, f32) {
        let d = (p - self.image.min) / self.scale;
        (d.x - 0.5, d.y - 0.5)
    }
}

impl SceneView {
    /// Drops every cache: a new document is open.
    pub fn forget(&mut self) {
        self.textures.clear();
        self.derived.clear();
        self.zoom = 1.0;
        self.pan = Vec2::ZERO;
    }

    fn texture(
        &mut self,
        ctx: &egui::Context,
        key: String,
        make: impl FnOnce() -> egui::ColorImage,
    ) -> egui::TextureId {
        // Keep the cache from growing without bound while stepping through long plans.
        if self.textures.len() > 64 {
            self.textures.clear();
        }
        self.textures
            .entry(key.clone())
            .or_insert_with(|| ctx.load_texture(key, make(), TextureOptions::NEAREST))
            .id()
    }

    fn derived(&mut self, state: &State) -> Arc<Derived> {
        if self.derived.len() > 64 {
            self.derived.clear();
        }
        self.derived
            .entry(state.id)
            .or_insert_with(|| Arc::new(Derived::of(&state.scene)))
            .clone()
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, input: &Input) -> Output {
        if self.zoom <= 0.0 {
            self.zoom = 1.0;
        }
        let scene = &input.state.scene;
        let ctx = ui.ctx().clone();
        let (rect, response) = ui.allocate_exact_size(ui.available_size(), Sense::click_and_drag());
        response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Image, true, "Scene view"));
        // Zoom about the pointer, pan by dragging; double-click resets.
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0
                && let Some(p) = response.hover_pos()
            {
                let factor = (scroll * 0.002).exp();
                let centre = rect.center() + self.pan;
                self.pan += (p - centre) * (1.0 - factor);
                self.zoom = (self.zoom * factor).clamp(0.2, 20.0);
            }
        }
        if response.dragged() {
            self.pan += response.drag_delta();
        }
        if response.double_clicked() {
            self.zoom = 1.0;
            self.pan = Vec2::ZERO;
        }
        let (w, h) = (scene.camera.width as f32, scene.camera.height as f32);
        let scale = (rect.width() / w).min(rect.height() / h) * self.zoom;
        let map = Mapping {
            image: Rect::from_center_size(rect.center() + self.pan, vec2(w * scale, h * scale)),
            scale,
        };
        let painter = ui.painter_at(rect);
        let uv = Rect::from_min_max(pos2(0.0, 0.0), pos2(1.0, 1.0));
        let id = input.state.id;
        let s = input.settings;
        let base = if s.show_colour {
            self.texture(&ctx, format!("{id}-colour"), || {
                colours::colour_image(scene)
            })
        } else {
            self.texture(&ctx, format!("{id}-depth"), || colours::depth_image(scene))
        };
        painter.image(base, map.image, uv, Color32::WHITE);
        if s.overlays.masks {
            let t = self.texture(&ctx, format!("{id}-masks"), || colours::mask_image(scene));
            painter.image(t, map.image, uv, Color32::WHITE);
        }
        let heat_target = input.selection.filter(|_| s.overlays.heatmap);
        if let (Some(target), Some(a)) = (heat_target, input.analysis)
            && let Some(p) = a.predictions.iter().find(|p| p.target == target)
        {
            let threshold = s.overlays.threshold;
            let key = format!("{id}-heat-{}-{target}-{:.3}", s.predictor.name(), threshold);
            let t = self.texture(&ctx, key, || colours::heat_image(&p.heatmap, threshold));
            painter.image(t, map.image, uv, Color32::WHITE);
        }
        let derived = self.derived(input.state);
        if s.overlays.boxes {
            for o in &scene.objects {
                let b = o.bbox;
                let r = Rect::from_min_max(
                    map.to_screen(b.x as f32 - 0.5, b.y as f32 - 0.5),
                    map.to_screen((b.x + b.width) as f32 - 0.5, (b.y + b.height) as f32 - 0.5),
                );
                let selected = input.selection == Some(o.id);
                let stroke = if selected {
                    Stroke::new(3.0, Color32::WHITE)
                } else {
                    Stroke::new(1.5, colours::object(o.id))
                };
                painter.rect_stroke(r, 0.0, stroke, StrokeKind::Middle);
                painter.text(
                    r.left_top() + vec2(3.0, 2.0),
                    Align2::LEFT_TOP,
                    format!("{} {}", o.id, o.label),
                    FontId::proportional(12.0),
                    Color32::WHITE,
                );
            }
        } else if let Some(sel) = input.selection.and_then(|id| scene.object(id)) {
            let b = sel.bbox;
            let r = Rect::from_min_max(
                map.to_screen(b.x as f32 - 0.5, b.y as f32 - 0.5),
                map.to_screen((b.x + b.width) as f32 - 0.5, (b.y + b.height) as f32 - 0.5),
            );
            painter.rect_stroke(r, 0.0, Stroke::new(3.0, Color32::WHITE), StrokeKind::Middle);
        }
        let pointer = response.hover_pos();
        let mut hovered_edge: Option<(ObjectId, ObjectId, f64)> = None;
        if s.overlays.support
            && let Some(a) = input.analysis
        {
            for (sup, dep, score) in a.graph.edges() {
                let (Some(from), Some(to)) =
                    (derived.centroids.get(&sup), derived.centroids.get(&dep))
                else {
                    continue;
                };
                let (p, q) = (map.to_screen(from.0, from.1), map.to_screen(to.0, to.1));
                painter.arrow(p, q - p, Stroke::new(2.5, SUPPORT));
                if let Some(m) = pointer
                    && distance_to_segment(m, p, q) < 6.0
                {
                    hovered_edge = Some((sup, dep, score));
                }
            }
        }
        if let Some(relations) = input.annotations {
            for (sup, dep) in relations {
                let (Some(from), Some(to)) =
                    (derived.centroids.get(sup), derived.centroids.get(dep))
                else {
                    continue;
                };
                let (p, q) = (
                    map.to_screen(from.0 + 4.0, from.1 + 4.0),
                    map.to_screen(to.0 + 4.0, to.1 + 4.0),
                );
                painter.arrow(p, q - p, Stroke::new(3.0, ANNOTATION));
            }
            if let Some(c) = input
                .pending_supporter
                .and_then(|p| derived.centroids.get(&p))
            {
                painter.circle_stroke(map.to_screen(c.0, c.1), 14.0, Stroke::new(3.0, ANNOTATION));
            }
        }
        if s.overlays.candidates && scene.objects_without_boxes().is_empty() {
            let [cw, ch, _] = s.new_object;
            for c in candidates(scene, cw, ch, s.margin) {
                draw_candidate(&painter, &map, scene, &c);
            }
        }
        if s.overlays.grasp_order {
            self.grasp_overlay(&painter, &map, input, &derived);
        }
        // Below the image where there is room, so that it covers nothing; else over its foot.
        let legend_at = pos2(
            map.image.left().max(rect.left()) + 12.0,
            (map.image.bottom() + 14.0).min(rect.bottom() - 36.0),
        );
        self.legends(&painter, legend_at, input, &derived);
        let under = |p: Pos2| -> Option<ObjectId> {
            let (x, y) = map.to_pixel(p);
            let (x, y) = (x.round(), y.round());
            if x < 0.0 || y < 0.0 || x >= w || y >= h {
                return None;
            }
            let id = scene.masks.get_pixel(x as u32, y as u32).0[0];
            (id != 0).then_some(id)
        };
        let hovered = pointer.and_then(under);
        if let Some((sup, dep, score)) = hovered_edge {
            response
                .clone()
                .on_hover_text_at_pointer(format!("{sup} supports {dep}\nscore {score:.2}"));
        } else if let Some(id) = hovered {
            response
                .clone()
                .on_hover_text_at_pointer(tooltip(scene, id, input.analysis));
        }
        if let Some(points) = input.sketch {
            let on_screen: Vec<Pos2> = points
                .iter()
                .map(|p| map.to_screen(p[0] as f32, p[1] as f32))
                .collect();
            for pair in on_screen.windows(2) {
                painter.line_segment([pair[0], pair[1]], Stroke::new(2.0, SKETCH));
            }
            for p in &on_screen {
                painter.circle_filled(*p, 3.0, SKETCH);
            }
        }
        let click_at = response
            .clicked()
            .then(|| response.interact_pointer_pos())
            .flatten();
        Output {
            clicked: click_at.and_then(under),
            clicked_pixel: click_at.map(|p| map.to_pixel(p)),
        }
    }

    fn grasp_overlay(&self, painter: &egui::Painter, map: &Mapping, input: &Input, d: &Derived) {
        let scene = &input.state.scene;
        let order: Vec<ObjectId> = match (input.plan, input.analysis) {
            (Some(plan), _) => plan
                .steps
                .iter()
                .filter(|s| s.action == Action::Extract)
                .map(|s| s.object)
                .collect(),
            (None, Some(a)) => a.order.clone(),
            (None, None) => Vec::new(),
        };
        for (rank, id) in order.iter().enumerate() {
            let Some(c) = d.centroids.get(id) else {
                continue;
            };
            let p = map.to_screen(c.0, c.1) + vec2(0.0, -16.0);
            painter.circle_filled(p, 10.0, Color32::from_rgb(250, 250, 250));
            painter.circle_stroke(p, 10.0, Stroke::new(1.5, Color32::BLACK));
            painter.text(
                p,
                Align2::CENTER_CENTER,
                (rank + 1).to_string(),
                FontId::proportional(12.0),
                Color32::BLACK,
            );
        }
        // The plan's grasps: the two finger pads of each extract's grasp on the state shown.
        let Some(plan) = input.plan else { return };
        let gripper = Gripper::default();
        for step in plan.steps.iter().filter(|s| s.action == Action::Extract) {
            let (Some(kind), Some(_)) = (step.grasp, scene.object(step.object)) else {
                continue;
            };
            let Some(g) = grasp::candidates(scene, step.object, &gripper)
                .into_iter()
                .find(|g| g.kind == kind)
            else {
                continue;
            };
            let offset = g.closing * (g.width / 2.0 + gripper.finger_thickness / 2.0);
            let pads: Vec<Pos2> = [g.centre + offset, g.centre - offset]
                .iter()
                .filter_map(|p| project(scene, p).map(|(u, v)| map.to_screen(u, v)))
                .collect();
            if let [a, b] = pads[..] {
                let colour = Color32::from_rgb(255, 220, 0);
                painter.line_segment([a, b], Stroke::new(1.0, colour));
                for p in [a, b] {
                    painter.rect_filled(Rect::from_center_size(p, vec2(7.0, 7.0)), 1.0, colour);
                }
            }
        }
    }

    fn legends(&self, painter: &egui::Painter, origin: Pos2, input: &Input, d: &Derived) {
        let s = input.settings;
        let bar = |origin: Pos2, colour: &dyn Fn(f32) -> Color32, left: String, right: String| {
            let (w, h) = (160.0, 10.0);
            let n = 32;
            for k in 0..n {
                let t = k as f32 / (n - 1) as f32;
                let r = Rect::from_min_size(
                    origin + vec2(t * (w - w / n as f32), 0.0),
                    vec2(w / n as f32 + 0.5, h),
                );
                painter.rect_filled(r, 0.0, colour(t));
            }
            painter.text(
                origin + vec2(0.0, h + 2.0),
                Align2::LEFT_TOP,
                left,
                FontId::proportional(11.0),
                Color32::WHITE,
            );
            painter.text(
                origin + vec2(w, h + 2.0),
                Align2::RIGHT_TOP,
                right,
                FontId::proportional(11.0),
                Color32::WHITE,
            );
        };
        painter.rect_filled(
            Rect::from_min_size(origin - vec2(6.0, 6.0), vec2(360.0, 34.0)),
            4.0,
            Color32::from_black_alpha(160),
        );
        if !s.show_colour {
            let (lo, hi) = d.depth_range;
            bar(
                origin,
                &colours::depth_colour,
                format!("{:.0} mm", lo * 1000.0),
                format!("depth {:.0} mm", hi * 1000.0),
            );
        }
        if s.overlays.heatmap && input.selection.is_some() {
            let o = origin + vec2(185.0, 0.0);
            bar(o, &colours::heat_colour, "0".into(), "collapse 1".into());
            let x = o.x + s.overlays.threshold * 160.0;
            painter.vline(x, o.y - 3.0..=o.y + 13.0, Stroke::new(2.0, Color32::WHITE));
        }
    }
}

/// Pixel coordinates of a world point in the scene's camera.
fn project(scene: &Scene, p: &Point3<f64>) -> Option<(f32, f32)> {
    let c = scene.camera.to_camera(p);
    scene
        .camera
        .project_camera(&c)
        .map(|(u, v)| (u as f32, v as f32))
}

/// A candidate's front-view rectangle, drawn in the plane of the front face of the object it
/// belongs to: green free, orange occupied, grey outside the shelf.
fn draw_candidate(painter: &egui::Painter, map: &Mapping, scene: &Scene, c: &Candidate) {
    let Some(owner) = scene.object(c.object).and_then(|o| o.box3d) else {
        return;
    };
    let y = owner.aabb().0.y;
    let a = &c.area;
    let to_world =
        |x_mm: f64, y_mm: f64| Point3::new(x_mm / 1000.0, y, scene.shelf.height - y_mm / 1000.0);
    let corners = [
        to_world(a.x - a.w / 2.0, a.y - a.h / 2.0),
        to_world(a.x + a.w / 2.0, a.y - a.h / 2.0),
        to_world(a.x + a.w / 2.0, a.y + a.h / 2.0),
        to_world(a.x - a.w / 2.0, a.y + a.h / 2.0),
    ];
    let points: Vec<Pos2> = corners
        .iter()
        .filter_map(|p| project(scene, p).map(|(u, v)| map.to_screen(u, v)))
        .collect();
    if points.len() != 4 {
        return;
    }
    let colour = match (c.free, c.inside) {
        (_, false) => Color32::from_gray(150),
        (true, true) => Color32::from_rgb(60, 220, 90),
        (false, true) => Color32::from_rgb(240, 150, 30),
    };
    let mut closed = points.clone();
    closed.push(points[0]);
    painter.line(closed, Stroke::new(2.0, colour));
    painter.text(
        points[0] + vec2(2.0, 2.0),
        Align2::LEFT_TOP,
        format!("{} {}", c.side.name(), c.object),
        FontId::proportional(10.0),
        colour,
    );
}

fn distance_to_segment(p: Pos2, a: Pos2, b: Pos2) -> f32 {
    let ab = b - a;
    let t = ((p - a).dot(ab) / ab.length_sq().max(1e-6)).clamp(0.0, 1.0);
    (p - (a + ab * t)).length()
}

/// Id, label, size, and who holds it up and what it holds up.
pub fn tooltip(scene: &Scene, id: ObjectId, analysis: Option<&Analysis>) -> String {
    let Some(o) = scene.object(id) else {
        return format!("object {id}");
    };
    let mut text = format!("object {id}  {}", o.label);
    if let Some(b) = o.box3d {
        text.push_str(&format!(
            "\nsize {:.0} x {:.0} x {:.0} mm",
            b.size.x * 1000.0,
            b.size.y * 1000.0,
            b.size.z * 1000.0
        ));
    }
    if let Some(a) = analysis {
        let list = |v: Vec<(ObjectId, f64)>| {
            if v.is_empty() {
                "none".to_string()
            } else {
                v.iter()
                    .map(|(id, s)| format!("{id} ({s:.2})"))
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        };
        text.push_str(&format!("\nheld up by: {}", list(a.graph.supporters(id))));
        text.push_str(&format!("\nholds up: {}", list(a.graph.supported(id))));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn screen_and_pixel_coordinates_agree() {
        let map = Mapping {
            image: Rect::from_min_size(pos2(100.0, 50.0), vec2(640.0, 480.0)),
            scale: 1.0,
        };
        let p = map.to_screen(10.0, 20.0);
        assert_eq!(p, pos2(110.5, 70.5));
        assert_eq!(map.to_pixel(p), (10.0, 20.0));
        assert!(
            (distance_to_segment(pos2(0.0, 5.0), pos2(0.0, 0.0), pos2(10.0, 0.0)) - 5.0).abs()
                < 1e-6
        );
    }
}
