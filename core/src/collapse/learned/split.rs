//! The collapse network cut in two graphs: what reads only the depth runs once per scene, the
//! rest once per target.
//!
//! Every target of a scene shares its depth, so the depth branch is the same work for each of
//! them. So is part of every decoder convolution fed by a concatenation of depth features with
//! target features: a convolution of a concatenation is the sum of the convolutions of its
//! parts (zero padding keeps that exact), so such a convolution is cut along its input channels,
//! the share that reads depth features moves, with the bias, into the scene graph, and the
//! target graph adds it back in. On the shipped network this takes 58 % of the multiply-adds
//! out of the per-target pass. The cut is made on the ONNX graph when the model is loaded, so
//! the file stays the one that training exported and its card describes.

use std::collections::{HashMap, HashSet};

use tract_onnx::pb::tensor_shape_proto::dimension::Value::DimValue;
use tract_onnx::pb::{
    AttributeProto, GraphProto, ModelProto, NodeProto, TensorProto, TypeProto, ValueInfoProto,
    type_proto,
};

/// ONNX's code for 32-bit floats.
const FLOAT: i32 = 1;

/// The two graphs and what passes between them.
#[derive(Debug, Clone)]
pub struct SplitModel {
    /// Inputs: the depth. Outputs: every link except the depth itself, in `links` order.
    pub scene: ModelProto,
    /// Inputs: the target mask, then every link. Outputs: the model's.
    pub target: ModelProto,
    /// Tensors the target graph reads from the scene side; the depth input itself is one when a
    /// target-side node reads it directly.
    pub links: Vec<String>,
    /// Name of the depth input, which the scene graph takes.
    pub depth: String,
}

/// [`split`] on an encoded model, the two graphs encoded as ONNX files, so that a second
/// runtime can run the same two parts. `None` as for [`split`].
pub fn split_files(
    model: &[u8],
    depth: &str,
    target: &str,
) -> Result<Option<[Vec<u8>; 2]>, prost::DecodeError> {
    use prost::Message;
    let proto = ModelProto::decode(model)?;
    Ok(split(&proto, depth, target).map(|s| [s.scene.encode_to_vec(), s.target.encode_to_vec()]))
}

/// Which inputs a tensor depends on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Side {
    /// Neither input: weights and constants.
    Constant,
    /// The depth only.
    Scene,
    /// The target mask (and perhaps the depth).
    Target,
}

/// Cuts `model` in two around its inputs `depth` and `target`. `None` when there is nothing to
/// share between targets, or the graph has a form this does not handle (other inputs,
/// subgraphs); the caller then runs the model whole.
pub fn split(model: &ModelProto, depth: &str, target: &str) -> Option<SplitModel> {
    let graph = model.graph.as_ref()?;
    let mut initializers: HashMap<String, TensorProto> = graph
        .initializer
        .iter()
        .map(|t| (t.name.clone(), t.clone()))
        .collect();
    let inputs: Vec<&ValueInfoProto> = graph
        .input
        .iter()
        .filter(|i| !initializers.contains_key(&i.name))
        .collect();
    if inputs.len() != 2
        || !inputs.iter().any(|i| i.name == depth)
        || !inputs.iter().any(|i| i.name == target)
    {
        return None;
    }
    // Control flow carries subgraphs whose dependencies this does not follow.
    if graph.node.iter().any(|n| {
        n.attribute
            .iter()
            .any(|a| a.g.is_some() || !a.graphs.is_empty())
    }) {
        return None;
    }
    let nodes = cut_convolutions(graph, depth, target, &mut initializers);
    let sides = sides(&nodes, depth, target);
    let side_of = |name: &str| sides.get(name).copied().unwrap_or(Side::Constant);
    let node_side = |n: &NodeProto| {
        n.output
            .iter()
            .map(|o| side_of(o))
            .max()
            .unwrap_or(Side::Constant)
    };
    if graph
        .output
        .iter()
        .any(|o| side_of(&o.name) != Side::Target)
    {
        return None;
    }

    // Links: scene-side tensors that target-side nodes read, in the order first read.
    let mut links: Vec<String> = Vec::new();
    for n in nodes.iter().filter(|n| node_side(n) == Side::Target) {
        for i in &n.input {
            if side_of(i) == Side::Scene && !links.contains(i) {
                links.push(i.clone());
            }
        }
    }
    if links.iter().all(|l| l == depth) {
        return None;
    }

    let scene_nodes = nodes_for(&nodes, Side::Scene, &node_side);
    let target_nodes = nodes_for(&nodes, Side::Target, &node_side);
    let scene_outputs: Vec<ValueInfoProto> = links
        .iter()
        .filter(|l| *l != depth)
        .map(|l| float_value(l))
        .collect();
    let depth_input = inputs.iter().find(|i| i.name == depth)?;
    let target_input = inputs.iter().find(|i| i.name == target)?;
    let scene = with_graph(
        model,
        graph,
        "scene",
        scene_nodes,
        vec![(*depth_input).clone()],
        scene_outputs,
        &initializers,
    );
    let mut target_inputs = vec![(*target_input).clone()];
    target_inputs.extend(links.iter().map(|l| {
        if l == depth {
            (*depth_input).clone()
        } else {
            float_value(l)
        }
    }));
    let target_graph = with_graph(
        model,
        graph,
        "target",
        target_nodes,
        target_inputs,
        graph.output.clone(),
        &initializers,
    );
    Some(SplitModel {
        scene,
        target: target_graph,
        links,
        depth: depth.to_owned(),
    })
}

/// Which side every tensor is on, from the graph's inputs forward (ONNX lists nodes in
/// topological order).
fn sides(nodes: &[NodeProto], depth: &str, target: &str) -> HashMap<String, Side> {
    let mut sides = HashMap::from([
        (depth.to_owned(), Side::Scene),
        (target.to_owned(), Side::Target),
    ]);
    for n in nodes {
        let side = n
            .input
            .iter()
            .filter_map(|i| sides.get(i).copied())
            .max()
            .unwrap_or(Side::Constant);
        for o in &n.output {
            sides.insert(o.clone(), side);
        }
    }
    sides
}

/// The nodes of one side, and the constant nodes that side reads, in graph order.
fn nodes_for(
    nodes: &[NodeProto],
    side: Side,
    node_side: &impl Fn(&NodeProto) -> Side,
) -> Vec<NodeProto> {
    let read: HashSet<&str> = nodes
        .iter()
        .filter(|n| node_side(n) == side)
        .flat_map(|n| n.input.iter().map(String::as_str))
        .collect();
    nodes
        .iter()
        .filter(|n| {
            let s = node_side(n);
            s == side || (s == Side::Constant && n.output.iter().any(|o| read.contains(o.as_str())))
        })
        .cloned()
        .collect()
}

fn with_graph(
    model: &ModelProto,
    graph: &GraphProto,
    part: &str,
    node: Vec<NodeProto>,
    input: Vec<ValueInfoProto>,
    output: Vec<ValueInfoProto>,
    initializers: &HashMap<String, TensorProto>,
) -> ModelProto {
    let read: HashSet<&str> = node
        .iter()
        .flat_map(|n| n.input.iter().map(String::as_str))
        .collect();
    let mut initializer: Vec<TensorProto> = initializers
        .values()
        .filter(|t| read.contains(t.name.as_str()))
        .cloned()
        .collect();
    initializer.sort_by(|a, b| a.name.cmp(&b.name));
    ModelProto {
        graph: Some(GraphProto {
            name: format!("{}-{part}", graph.name),
            node,
            initializer,
            input,
            output,
            ..GraphProto::default()
        }),
        ..model.clone()
    }
}

fn float_value(name: &str) -> ValueInfoProto {
    ValueInfoProto {
        name: name.to_owned(),
        r#type: Some(TypeProto {
            value: Some(type_proto::Value::TensorType(type_proto::Tensor {
                elem_type: FLOAT,
                shape: None,
            })),
            ..TypeProto::default()
        }),
        ..ValueInfoProto::default()
    }
}

fn attribute<'a>(node: &'a NodeProto, name: &str) -> Option<&'a AttributeProto> {
    node.attribute.iter().find(|a| a.name == name)
}

/// The graph's nodes with every convolution of a concatenation that mixes scene-side and
/// target-side tensors cut in two (new weights go into `initializers`).
fn cut_convolutions(
    graph: &GraphProto,
    depth: &str,
    target: &str,
    initializers: &mut HashMap<String, TensorProto>,
) -> Vec<NodeProto> {
    let sides = sides(&graph.node, depth, target);
    let channels = channels(graph, initializers);
    let mut readers: HashMap<&str, usize> = HashMap::new();
    for n in &graph.node {
        for i in &n.input {
            *readers.entry(i.as_str()).or_default() += 1;
        }
    }
    for o in &graph.output {
        *readers.entry(o.name.as_str()).or_default() += 1;
    }
    let producers: HashMap<&str, &NodeProto> = graph
        .node
        .iter()
        .flat_map(|n| n.output.iter().map(move |o| (o.as_str(), n)))
        .collect();

    let mut cut_concats: HashSet<&str> = HashSet::new();
    let mut replacements: HashMap<usize, Vec<NodeProto>> = HashMap::new();
    for (index, conv) in graph.node.iter().enumerate() {
        if conv.op_type != "Conv" || conv.input.is_empty() {
            continue;
        }
        let Some(concat) = producers.get(conv.input[0].as_str()) else {
            continue;
        };
        let on_axis_one = attribute(concat, "axis").is_some_and(|a| a.i == 1);
        let single_group = attribute(conv, "group").is_none_or(|a| a.i == 1);
        if concat.op_type != "Concat"
            || !on_axis_one
            || !single_group
            || readers.get(conv.input[0].as_str()) != Some(&1)
        {
            continue;
        }
        let side_of = |t: &str| sides.get(t).copied().unwrap_or(Side::Constant);
        let (scene, rest): (Vec<Part>, Vec<Part>) = concat
            .input
            .iter()
            .enumerate()
            .partition(|(_, t)| side_of(t) == Side::Scene);
        if scene.is_empty() || rest.is_empty() {
            continue;
        }
        let Some(pieces) = cut_weights(conv, concat, &channels, initializers, &scene) else {
            continue;
        };
        let [scene_weights, rest_weights] = pieces;
        let output = &conv.output[0];
        let mut nodes = Vec::new();
        let scene_in = joined(&mut nodes, concat, &scene, &format!("{output}/scene_in"));
        let rest_in = joined(&mut nodes, concat, &rest, &format!("{output}/target_in"));
        let scene_part = format!("{output}/scene_part");
        let rest_part = format!("{output}/target_part");
        let mut scene_inputs = vec![scene_in, scene_weights.name.clone()];
        scene_inputs.extend(conv.input.get(2).cloned());
        nodes.push(NodeProto {
            name: format!("{}/scene", conv.name),
            input: scene_inputs,
            output: vec![scene_part.clone()],
            ..conv.clone()
        });
        nodes.push(NodeProto {
            name: format!("{}/target", conv.name),
            input: vec![rest_in, rest_weights.name.clone()],
            output: vec![rest_part.clone()],
            ..conv.clone()
        });
        nodes.push(NodeProto {
            name: format!("{}/sum", conv.name),
            op_type: "Add".into(),
            input: vec![rest_part, scene_part],
            output: vec![output.clone()],
            ..NodeProto::default()
        });
        for w in [scene_weights, rest_weights] {
            initializers.insert(w.name.clone(), w);
        }
        cut_concats.insert(concat.output[0].as_str());
        replacements.insert(index, nodes);
    }

    let mut nodes = Vec::with_capacity(graph.node.len() + 4 * replacements.len());
    for (index, node) in graph.node.iter().enumerate() {
        if node.output.iter().any(|o| cut_concats.contains(o.as_str())) {
            continue;
        }
        match replacements.remove(&index) {
            Some(cut) => nodes.extend(cut),
            None => nodes.push(node.clone()),
        }
    }
    nodes
}

/// One input of a concatenation: its position and its tensor.
type Part<'a> = (usize, &'a String);

/// The concatenation of some of `concat`'s inputs, as a new node when there are several.
fn joined(nodes: &mut Vec<NodeProto>, concat: &NodeProto, parts: &[Part], name: &str) -> String {
    if let [(_, only)] = parts {
        return (*only).clone();
    }
    nodes.push(NodeProto {
        name: name.to_owned(),
        input: parts.iter().map(|(_, t)| (*t).clone()).collect(),
        output: vec![name.to_owned()],
        ..concat.clone()
    });
    name.to_owned()
}

/// The convolution's weights cut along the input channels: the columns of the `scene` parts of
/// the concatenation, and the others. `None` when the weights or channel counts are unknown.
fn cut_weights(
    conv: &NodeProto,
    concat: &NodeProto,
    channels: &HashMap<String, i64>,
    initializers: &HashMap<String, TensorProto>,
    scene: &[Part],
) -> Option<[TensorProto; 2]> {
    let weights = initializers.get(conv.input.get(1)?)?;
    let values = floats(weights)?;
    let [out, cin, kh, kw] = <[i64; 4]>::try_from(weights.dims.as_slice()).ok()?;
    let widths: Vec<i64> = concat
        .input
        .iter()
        .map(|t| channels.get(t).copied())
        .collect::<Option<_>>()?;
    if widths.iter().sum::<i64>() != cin || values.len() as i64 != out * cin * kh * kw {
        return None;
    }
    let kernel = (kh * kw) as usize;
    let mut starts = Vec::with_capacity(widths.len());
    let mut at = 0;
    for w in &widths {
        starts.push(at);
        at += *w as usize;
    }
    let scene_parts: HashSet<usize> = scene.iter().map(|(i, _)| *i).collect();
    let piece = |take_scene: bool, suffix: &str| {
        let parts: Vec<usize> = (0..widths.len())
            .filter(|i| scene_parts.contains(i) == take_scene)
            .collect();
        let columns: Vec<usize> = parts
            .iter()
            .flat_map(|&p| starts[p]..starts[p] + widths[p] as usize)
            .collect();
        let mut data = Vec::with_capacity(out as usize * columns.len() * kernel * 4);
        for o in 0..out as usize {
            for &c in &columns {
                let at = (o * cin as usize + c) * kernel;
                for v in &values[at..at + kernel] {
                    data.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
        TensorProto {
            name: format!("{}/{suffix}", weights.name),
            dims: vec![out, columns.len() as i64, kh, kw],
            data_type: FLOAT,
            raw_data: data,
            ..TensorProto::default()
        }
    };
    Some([piece(true, "scene"), piece(false, "target")])
}

fn floats(t: &TensorProto) -> Option<Vec<f32>> {
    if t.data_type != FLOAT || !t.external_data.is_empty() {
        return None;
    }
    if !t.float_data.is_empty() {
        return Some(t.float_data.clone());
    }
    if !t.raw_data.len().is_multiple_of(4) {
        return None;
    }
    Some(
        t.raw_data
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect(),
    )
}

/// Channel counts (axis 1) of the tensors where they follow from the inputs' declared shapes
/// and the convolutions' weights; unknown elsewhere.
fn channels(
    graph: &GraphProto,
    initializers: &HashMap<String, TensorProto>,
) -> HashMap<String, i64> {
    let mut channels = HashMap::new();
    for input in &graph.input {
        let declared = input.r#type.as_ref().and_then(|t| match &t.value {
            Some(type_proto::Value::TensorType(tensor)) => tensor.shape.as_ref(),
            _ => None,
        });
        if let Some(dim) = declared.and_then(|s| s.dim.get(1))
            && let Some(DimValue(v)) = dim.value
        {
            channels.insert(input.name.clone(), v);
        }
    }
    // Element-wise and pooling operators keep their first input's channels.
    const KEEP: &[&str] = &[
        "Relu",
        "LeakyRelu",
        "Sigmoid",
        "Tanh",
        "Clip",
        "Identity",
        "Resize",
        "Upsample",
        "BatchNormalization",
        "MaxPool",
        "AveragePool",
        "Add",
        "Sub",
        "Mul",
        "Div",
    ];
    for n in &graph.node {
        let known = match n.op_type.as_str() {
            "Conv" => n
                .input
                .get(1)
                .and_then(|w| initializers.get(w))
                .and_then(|w| w.dims.first().copied()),
            "Concat" if attribute(n, "axis").is_some_and(|a| a.i == 1) => n
                .input
                .iter()
                .map(|i| channels.get(i).copied())
                .sum::<Option<i64>>(),
            op if KEEP.contains(&op) => n.input.first().and_then(|i| channels.get(i).copied()),
            _ => None,
        };
        if let (Some(c), Some(o)) = (known, n.output.first()) {
            channels.insert(o.clone(), c);
        }
    }
    channels
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message;

    fn bundled() -> ModelProto {
        ModelProto::decode(super::super::BUNDLED_MODEL).unwrap()
    }

    #[test]
    fn the_shipped_network_splits_at_its_depth_branch_and_decoder() {
        let split = split(&bundled(), "depth", "target").expect("splits");
        let scene = split.scene.graph.as_ref().unwrap();
        let target = split.target.graph.as_ref().unwrap();
        // Four depth-fed convolutions of concatenations (bottleneck and three decoder stages)
        // hand over their depth share; the depth features themselves stay on the scene side.
        assert_eq!(split.links.len(), 4, "{:?}", split.links);
        assert!(split.links.iter().all(|l| l.ends_with("/scene_part")));
        let names = |g: &GraphProto| g.input.iter().map(|i| i.name.clone()).collect::<Vec<_>>();
        assert_eq!(names(scene), ["depth"]);
        assert_eq!(names(target)[0], "target");
        assert!(!names(target).contains(&"depth".to_string()));
        let convs = |g: &GraphProto| g.node.iter().filter(|n| n.op_type == "Conv").count();
        // 8 depth-branch convolutions + 4 scene shares; 4 mask + 4 target shares + head.
        assert_eq!((convs(scene), convs(target)), (12, 9));
        // No target-side node is left in the scene graph, and no weight is lost.
        assert!(
            scene
                .node
                .iter()
                .all(|n| !n.input.contains(&"target".into()))
        );
        let weights = |g: &GraphProto| -> usize {
            g.initializer
                .iter()
                .map(|t| t.dims.iter().product::<i64>() as usize)
                .sum()
        };
        let whole = bundled().graph.unwrap();
        // The cut convolutions' biases now live in the scene graph only, their weights in two
        // pieces; every other tensor is where exactly one side reads it.
        assert_eq!(weights(scene) + weights(target), weights(&whole));
    }

    #[test]
    fn a_network_that_reads_depth_only_with_the_target_is_left_whole() {
        let mut model = bundled();
        let graph = model.graph.as_mut().unwrap();
        // Make the first depth convolution read the concatenation of depth and target.
        graph.node.insert(
            0,
            NodeProto {
                op_type: "Concat".into(),
                input: vec!["depth".into(), "target".into()],
                output: vec!["both".into()],
                attribute: vec![AttributeProto {
                    name: "axis".into(),
                    i: 1,
                    ..AttributeProto::default()
                }],
                ..NodeProto::default()
            },
        );
        graph.node[1].input[0] = "both".into();
        // The depth branch now depends on the target everywhere; only the depth input itself
        // would pass between the graphs, so there is nothing to share.
        assert!(split(&model, "depth", "target").is_none());
        assert!(split(&bundled(), "depth", "nonexistent").is_none());
    }
}
