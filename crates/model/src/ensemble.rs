//! Several encoders as one: their ONNX graphs side by side on one shared input, the
//! descriptors concatenated and scaled by 1/√M, so the result is unit length again and its
//! squared distance is the mean of the members' squared distances.
//!
//! Encoders trained from different seeds and data make different mistakes; summing their
//! distances averages the mistakes out (`models/README.md`, "Two encoders side by side"). As one
//! graph, every runtime — tract here, onnxruntime, the browser — sees one model with the usual
//! contract, and its SHA-256 keys the map like any other model's.
//!
//! Works on any members that keep the encoder contract (checked by loading each one) and take
//! the same input shape; each member keeps its own input transform inside its branch.

use std::collections::HashSet;

use prost::Message;
use tract_onnx::pb;

use crate::{Encoder, ModelError};

/// The name of the combined graph's input and output.
const INPUT: &str = "heatmap";
const OUTPUT: &str = "descriptor";

/// One ONNX model running every member of `members` (ONNX bytes) on the same input and giving
/// their descriptors end to end (member order), times 1/√M.
///
/// Refused: fewer than two members, a member that breaks the encoder contract, members with
/// different input shapes, batch declarations or ONNX opsets, and graphs with subgraphs
/// (If / Loop bodies, which would need their names rewritten too).
pub fn concat_encoders(members: &[&[u8]]) -> Result<Vec<u8>, ModelError> {
    if members.len() < 2 {
        return Err(ModelError::Input(format!("an ensemble needs at least two members, got {}", members.len())));
    }
    let contracts = members
        .iter()
        .enumerate()
        .map(|(k, bytes)| {
            Encoder::from_onnx_bytes(bytes).map(|e| e.contract()).map_err(|e| {
                let member = k + 1;
                match e {
                    ModelError::Load(m) => ModelError::Load(format!("member {member}: {m}")),
                    ModelError::Contract(m) => ModelError::Contract(format!("member {member}: {m}")),
                    ModelError::Input(m) => ModelError::Input(format!("member {member}: {m}")),
                    ModelError::Run(m) => ModelError::Run(format!("member {member}: {m}")),
                }
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let first = contracts[0];
    for (k, c) in contracts.iter().enumerate().skip(1) {
        if (c.angle_bins, c.range_bins, c.batched) != (first.angle_bins, first.range_bins, first.batched) {
            return Err(ModelError::Contract(format!(
                "member {} takes [{}, 1, {}, {}], member 1 [{}, 1, {}, {}]; members must share their input",
                k + 1,
                if c.batched { "N" } else { "1" },
                c.angle_bins,
                c.range_bins,
                if first.batched { "N" } else { "1" },
                first.angle_bins,
                first.range_bins
            )));
        }
    }
    let models = members
        .iter()
        .enumerate()
        .map(|(k, bytes)| {
            pb::ModelProto::decode(*bytes).map_err(|e| ModelError::Load(format!("member {}: {e}", k + 1)))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let opset = |m: &pb::ModelProto| {
        let mut o: Vec<(String, i64)> = m.opset_import.iter().map(|o| (o.domain.clone(), o.version)).collect();
        o.sort();
        o
    };
    for (k, m) in models.iter().enumerate().skip(1) {
        if opset(m) != opset(&models[0]) {
            return Err(ModelError::Contract(format!(
                "member {} imports opsets {:?}, member 1 {:?}; one graph has one opset",
                k + 1,
                opset(m),
                opset(&models[0])
            )));
        }
    }

    // Below opset 7 a Mul by a scalar needs `broadcast`, and below IR 4 every initialiser must
    // also be a graph input: neither is worth supporting for a new model.
    let default_opset = models[0].opset_import.iter().find(|o| o.domain.is_empty() || o.domain == "ai.onnx");
    if default_opset.is_some_and(|o| o.version < 7) {
        return Err(ModelError::Contract(format!(
            "the members use ONNX opset {}; an ensemble needs opset 7 or later",
            default_opset.map_or(0, |o| o.version)
        )));
    }
    let ir_version = models.iter().map(|m| m.ir_version).max().unwrap_or(0).max(4);
    let opset_import = models[0].opset_import.clone();

    let mut graph = pb::GraphProto { name: "mmplace_encoder_ensemble".into(), ..Default::default() };
    let mut branch_outputs = Vec::new();
    let mut shared_input = None;
    for (k, model) in models.into_iter().enumerate() {
        let member = k + 1;
        let g = model.graph.ok_or_else(|| ModelError::Load(format!("member {member} has no graph")))?;
        let initialised: HashSet<&str> = g.initializer.iter().map(|t| t.name.as_str()).collect();
        // Older exporters list the initialisers among the inputs too: the real input is the rest.
        let inputs: Vec<&pb::ValueInfoProto> =
            g.input.iter().filter(|i| !initialised.contains(i.name.as_str())).collect();
        let ([input], [output]) = (inputs.as_slice(), g.output.as_slice()) else {
            return Err(ModelError::Contract(format!(
                "member {member} has {} inputs and {} outputs; an encoder has one of each",
                inputs.len(),
                g.output.len()
            )));
        };
        if shared_input.is_none() {
            shared_input = Some(pb::ValueInfoProto { name: INPUT.into(), ..(*input).clone() });
        }
        let (input_name, output_name) = (input.name.clone(), output.name.clone());
        // Every name but the input's gets the member's prefix; "" (an omitted optional input)
        // stays empty.
        let rename = |name: &str| -> String {
            if name.is_empty() {
                String::new()
            } else if name == input_name {
                INPUT.into()
            } else {
                format!("m{member}/{name}")
            }
        };
        for mut node in g.node {
            if node.attribute.iter().any(|a| a.g.is_some() || !a.graphs.is_empty()) {
                return Err(ModelError::Contract(format!(
                    "member {member}: node {:?} ({}) has a subgraph, which an ensemble cannot rename",
                    node.name, node.op_type
                )));
            }
            node.input = node.input.iter().map(|n| rename(n)).collect();
            node.output = node.output.iter().map(|n| rename(n)).collect();
            if !node.name.is_empty() {
                node.name = format!("m{member}/{}", node.name);
            }
            graph.node.push(node);
        }
        for mut init in g.initializer {
            init.name = rename(&init.name);
            graph.initializer.push(init);
        }
        // Intermediate shape hints are dropped: a member's may name its own batch symbol.
        branch_outputs.push(rename(&output_name));
    }

    let scale = 1.0 / (branch_outputs.len() as f32).sqrt();
    graph.initializer.push(pb::TensorProto {
        name: "ensemble/scale".into(),
        dims: vec![],
        data_type: pb::tensor_proto::DataType::Float as i32,
        raw_data: scale.to_le_bytes().to_vec(),
        ..Default::default()
    });
    graph.node.push(pb::NodeProto {
        op_type: "Concat".into(),
        name: "ensemble/concat".into(),
        input: branch_outputs,
        output: vec!["ensemble/concat".into()],
        attribute: vec![pb::AttributeProto {
            name: "axis".into(),
            r#type: pb::attribute_proto::AttributeType::Int as i32,
            i: 1,
            ..Default::default()
        }],
        ..Default::default()
    });
    graph.node.push(pb::NodeProto {
        op_type: "Mul".into(),
        name: "ensemble/mul".into(),
        input: vec!["ensemble/concat".into(), "ensemble/scale".into()],
        output: vec![OUTPUT.into()],
        ..Default::default()
    });
    let input = shared_input.expect("at least two members were read");
    let batch = input_batch_dim(&input);
    graph.input.push(input);
    let total: usize = contracts.iter().map(|c| c.descriptor_dim).sum();
    graph.output.push(output_value_info(batch, total));

    let model = pb::ModelProto {
        ir_version,
        opset_import,
        // No version: the bytes (whose SHA-256 keys every map) depend on the members alone, so
        // the same members combined by another release make the same model.
        producer_name: "mmplace model concat".into(),
        graph: Some(graph),
        ..Default::default()
    };
    Ok(model.encode_to_vec())
}

fn input_batch_dim(input: &pb::ValueInfoProto) -> Option<pb::tensor_shape_proto::Dimension> {
    let pb::type_proto::Value::TensorType(t) = input.r#type.as_ref()?.value.as_ref()?;
    t.shape.as_ref()?.dim.first().cloned()
}

fn output_value_info(batch: Option<pb::tensor_shape_proto::Dimension>, dim: usize) -> pb::ValueInfoProto {
    use pb::tensor_shape_proto::{Dimension, dimension::Value};
    let batch = batch.unwrap_or(Dimension { value: Some(Value::DimParam("N".into())), ..Default::default() });
    let width = Dimension { value: Some(Value::DimValue(dim as i64)), ..Default::default() };
    pb::ValueInfoProto {
        name: OUTPUT.into(),
        r#type: Some(pb::TypeProto {
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: pb::tensor_proto::DataType::Float as i32,
                shape: Some(pb::TensorShapeProto { dim: vec![batch, width] }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}
