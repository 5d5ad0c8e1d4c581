//! The collapse prediction graph of the selected target, laid out by hierarchy level as in
//! paper 000 Fig. 6: the target on top, what it holds up below it, level by level; pruned
//! relations (those that skip a level) dashed.

use cairn_core::scene::ObjectId;
use cairn_core::support::{Analysis, Cpg};
use eframe::egui::{self, Align2, Color32, FontId, Pos2, Sense, Stroke, pos2, vec2};

use super::colours;

/// Draws the graph; returns an object the user clicked.
pub fn ui(ui: &mut egui::Ui, analysis: &Analysis, target: ObjectId) -> Option<ObjectId> {
    let cpg = Cpg::new(&analysis.graph, target);
    let depth = cpg.levels.values().copied().max().unwrap_or(0);
    let row = 56.0;
    let size = vec2(ui.available_width(), row * (depth as f32 + 1.0) + 20.0);
    let (rect, response) = ui.allocate_exact_size(size, Sense::click());
    let painter = ui.painter_at(rect);
    let mut at: Vec<(ObjectId, Pos2)> = Vec::new();
    for level in 0..=depth {
        let members: Vec<ObjectId> = cpg
            .levels
            .iter()
            .filter(|(_, l)| **l == level)
            .map(|(id, _)| *id)
            .collect();
        for (k, id) in members.iter().enumerate() {
            let x = rect.left() + rect.width() * (k as f32 + 1.0) / (members.len() as f32 + 1.0);
            let y = rect.top() + 24.0 + row * level as f32;
            at.push((*id, pos2(x, y)));
        }
    }
    let pos = |id: ObjectId| at.iter().find(|(o, _)| *o == id).map(|(_, p)| *p);
    for (s, t, _) in &cpg.edges {
        if let (Some(p), Some(q)) = (pos(*s), pos(*t)) {
            let dir = (q - p).normalized();
            painter.arrow(
                p + dir * 14.0,
                (q - p) - dir * 28.0,
                Stroke::new(2.0, Color32::LIGHT_BLUE),
            );
        }
    }
    for (s, t, _) in &cpg.pruned {
        if let (Some(p), Some(q)) = (pos(*s), pos(*t)) {
            painter.extend(egui::Shape::dashed_line(
                &[p, q],
                Stroke::new(1.0, Color32::GRAY),
                4.0,
                4.0,
            ));
        }
    }
    for (id, p) in &at {
        painter.circle_filled(*p, 13.0, colours::object(*id));
        let stroke = if *id == target {
            Stroke::new(3.0, Color32::WHITE)
        } else {
            Stroke::new(1.0, Color32::BLACK)
        };
        painter.circle_stroke(*p, 13.0, stroke);
        painter.text(
            *p,
            Align2::CENTER_CENTER,
            id.to_string(),
            FontId::proportional(12.0),
            Color32::BLACK,
        );
    }
    for level in 0..=depth {
        painter.text(
            pos2(rect.left() + 4.0, rect.top() + 24.0 + row * level as f32),
            Align2::LEFT_CENTER,
            format!("L{level}"),
            FontId::proportional(10.0),
            Color32::GRAY,
        );
    }
    ui.label(format!(
        "extract in this order: {}",
        cpg.extraction_order()
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    ));
    let click = response
        .interact_pointer_pos()
        .filter(|_| response.clicked())?;
    at.iter()
        .find(|(_, p)| (*p - click).length() < 14.0)
        .map(|(id, _)| *id)
}
