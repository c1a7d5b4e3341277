//! Writing the spatial encoder as ONNX (opset 13, symbolic batch) from plain weights, over the
//! protobuf types `tract_onnx::pb` exposes — independent of any training framework.
//!
//! The graph is the paper's (official `train.py`): per block Conv 3×3 (stride 1, padding 1) →
//! ReLU → MaxPool (2 along angle, 4 along range), then Flatten and an L2 norm written as
//! x / sqrt(Σx² + ε) (plain ops every runtime has). Ahead of the first block the graph may scale
//! its input ([`InputScale`]), so a model carries its own input transform.

use prost::Message;
use tract_onnx::pb;

use crate::ModelError;

/// What the graph does to its input (the heatmap ÷ its maximum) before the first convolution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum InputScale {
    /// Nothing: the max-normalised linear heatmap, as the paper's loader feeds it.
    #[default]
    Linear,
    /// `ln(1 + x / (mean(x) + ε))` per frame: the dynamic range compressed, the noise floor
    /// lifted to where the convolutions see it, and the frame's gain gone. The mean and not the
    /// median: ReduceMean is one pass in every runtime, a median a sort (1 point of recall@1
    /// apart for the pooled descriptors, `models/README.md`).
    LogOverMean,
}

/// Added to the frame mean in [`InputScale::LogOverMean`], so an all-zero input gives zeros,
/// not NaN.
pub const INPUT_MEAN_EPSILON: f32 = 1e-12;

impl InputScale {
    /// Apply the scaling to one input in place, as the graph does (the mean summed in f64).
    pub fn apply(self, input: &mut [f32]) {
        match self {
            InputScale::Linear => {}
            InputScale::LogOverMean => {
                let n = input.len().max(1) as f64;
                let mean = (input.iter().map(|&v| f64::from(v)).sum::<f64>() / n) as f32 + INPUT_MEAN_EPSILON;
                input.iter_mut().for_each(|v| *v = (*v / mean).ln_1p());
            }
        }
    }

    /// Its name in the CLI and in model cards.
    pub fn name(self) -> &'static str {
        match self {
            InputScale::Linear => "linear",
            InputScale::LogOverMean => "log-mean",
        }
    }
}

/// Shape of an encoder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Architecture {
    /// Input rows (angle bins).
    pub angle_bins: usize,
    /// Input columns (range bins).
    pub range_bins: usize,
    /// Output channels of each conv block.
    pub channels: Vec<usize>,
    /// Max-pool kernel = stride of each block, (angle, range); one per entry of `channels`.
    pub pools: Vec<(usize, usize)>,
    /// The scaling of the input inside the graph.
    pub input_scale: InputScale,
    /// Subtract each descriptor's mean before the L2 norm: the features after ReLU are all
    /// positive, so without it every descriptor points into the same orthant and their
    /// distances crowd together.
    pub center: bool,
}

impl Architecture {
    /// The paper's encoder: 64 × 768 input, channels 64-128-256-512, 6144-d descriptors, with
    /// the log input scale (the paper's loader feeds the linear heatmap; see [`InputScale`]).
    pub fn paper() -> Self {
        Architecture {
            angle_bins: 64,
            range_bins: 768,
            channels: vec![64, 128, 256, 512],
            pools: vec![(2, 4); 4],
            input_scale: InputScale::LogOverMean,
            center: false,
        }
    }

    /// The CPU-sized default: 32 × 512 input (every other angle bin of the 64-bin heatmap and
    /// the first 512 range bins), channels 16-32-64-128, log input scale, pools 2 × 4 in the
    /// first two blocks and 2 × 2 in the last two: a 2 × 8 grid of 128 channels, 2048-d. The
    /// last blocks pool less than the paper's 2 × 4 so the descriptor keeps where along range
    /// things are (8 cells of 3.1 m instead of 2 of 12 m), for 12 % more multiply-adds.
    pub fn default_cpu() -> Self {
        Architecture {
            angle_bins: 32,
            range_bins: 512,
            channels: vec![16, 32, 64, 128],
            pools: vec![(2, 4), (2, 4), (2, 2), (2, 2)],
            input_scale: InputScale::LogOverMean,
            center: false,
        }
    }

    /// Spatial size after the last block (angle, range); (0, 0) when the pools do not match
    /// the blocks or one is empty.
    pub fn output_grid(&self) -> (usize, usize) {
        if self.pools.len() != self.channels.len() || self.pools.iter().any(|&(a, r)| a == 0 || r == 0) {
            return (0, 0);
        }
        self.pools.iter().fold((self.angle_bins, self.range_bins), |(a, r), &(pa, pr)| (a / pa, r / pr))
    }

    /// Descriptor length.
    pub fn descriptor_dim(&self) -> usize {
        let (a, r) = self.output_grid();
        self.channels.last().copied().unwrap_or(1) * a * r
    }

    /// Input channels of block `k`.
    pub fn in_channels(&self, k: usize) -> usize {
        if k == 0 { 1 } else { self.channels[k - 1] }
    }
}

/// One conv block's parameters: weight `[out][in][3][3]` and bias `[out]`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvWeights {
    /// Kernel weights.
    pub weight: Vec<f32>,
    /// Biases.
    pub bias: Vec<f32>,
}

/// He-normal weights and zero biases from a seed (SplitMix64 + Box–Muller: reproducible on
/// every platform, no dependency).
pub fn random_weights(arch: &Architecture, seed: u64) -> Vec<ConvWeights> {
    let mut state = seed;
    let mut uniform = move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..arch.channels.len())
        .map(|k| {
            let (cin, cout) = (arch.in_channels(k), arch.channels[k]);
            let std = (2.0 / (9.0 * cin as f64)).sqrt();
            let weight = (0..cout * cin * 9)
                .map(|_| {
                    let (u1, u2) = (uniform().max(1e-12), uniform());
                    (std * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
                })
                .collect();
            ConvWeights { weight, bias: vec![0.0; cout] }
        })
        .collect()
}

fn tensor(name: &str, dims: &[usize], values: &[f32]) -> pb::TensorProto {
    pb::TensorProto {
        name: name.into(),
        dims: dims.iter().map(|&d| d as i64).collect(),
        data_type: pb::tensor_proto::DataType::Float as i32,
        raw_data: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
        ..Default::default()
    }
}

fn ints_attr(name: &str, values: &[i64]) -> pb::AttributeProto {
    pb::AttributeProto {
        name: name.into(),
        r#type: pb::attribute_proto::AttributeType::Ints as i32,
        ints: values.to_vec(),
        ..Default::default()
    }
}

fn int_attr(name: &str, value: i64) -> pb::AttributeProto {
    pb::AttributeProto {
        name: name.into(),
        r#type: pb::attribute_proto::AttributeType::Int as i32,
        i: value,
        ..Default::default()
    }
}

fn node(op: &str, inputs: &[&str], output: &str, attribute: Vec<pb::AttributeProto>) -> pb::NodeProto {
    pb::NodeProto {
        op_type: op.into(),
        name: output.into(),
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.into()],
        attribute,
        ..Default::default()
    }
}

fn value_info(name: &str, dims: &[Option<usize>]) -> pb::ValueInfoProto {
    use pb::tensor_shape_proto::{Dimension, dimension::Value};
    let dim = dims
        .iter()
        .map(|d| Dimension {
            value: Some(d.map_or(Value::DimParam("N".into()), |v| Value::DimValue(v as i64))),
            ..Default::default()
        })
        .collect();
    pb::ValueInfoProto {
        name: name.into(),
        r#type: Some(pb::TypeProto {
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: pb::tensor_proto::DataType::Float as i32,
                shape: Some(pb::TensorShapeProto { dim }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

/// The encoder `arch` with `weights` as ONNX bytes (input `heatmap` [N, 1, A, R], output
/// `descriptor` [N, D]).
pub fn encoder_onnx(arch: &Architecture, weights: &[ConvWeights]) -> Result<Vec<u8>, ModelError> {
    if weights.len() != arch.channels.len() {
        return Err(ModelError::Contract(format!("{} weight sets for {} blocks", weights.len(), arch.channels.len())));
    }
    if arch.descriptor_dim() == 0 {
        return Err(ModelError::Contract(format!(
            "a {}×{} input pools down to nothing",
            arch.angle_bins, arch.range_bins
        )));
    }
    let mut nodes = Vec::new();
    let mut inits = Vec::new();
    let mut prev = "heatmap".to_string();
    match arch.input_scale {
        InputScale::Linear => {}
        InputScale::LogOverMean => {
            inits.push(tensor("mean_eps", &[], &[INPUT_MEAN_EPSILON]));
            inits.push(tensor("one", &[], &[1.0]));
            nodes.push(node("ReduceMean", &[&prev], "input_mean", vec![ints_attr("axes", &[1, 2, 3])]));
            nodes.push(node("Add", &["input_mean", "mean_eps"], "input_mean_eps", vec![]));
            nodes.push(node("Div", &[&prev, "input_mean_eps"], "input_over_mean", vec![]));
            nodes.push(node("Add", &["input_over_mean", "one"], "input_plus_one", vec![]));
            nodes.push(node("Log", &["input_plus_one"], "input_log", vec![]));
            prev = "input_log".to_string();
        }
    }
    for (k, w) in weights.iter().enumerate() {
        let (cin, cout) = (arch.in_channels(k), arch.channels[k]);
        if w.weight.len() != cout * cin * 9 || w.bias.len() != cout {
            return Err(ModelError::Contract(format!(
                "block {k}: weights for {cin}→{cout} channels have the wrong size"
            )));
        }
        let (wn, bn) = (format!("conv{k}.weight"), format!("conv{k}.bias"));
        inits.push(tensor(&wn, &[cout, cin, 3, 3], &w.weight));
        inits.push(tensor(&bn, &[cout], &w.bias));
        let (c, r, p) = (format!("conv{k}"), format!("relu{k}"), format!("pool{k}"));
        nodes.push(node(
            "Conv",
            &[&prev, &wn, &bn],
            &c,
            vec![ints_attr("kernel_shape", &[3, 3]), ints_attr("pads", &[1, 1, 1, 1])],
        ));
        nodes.push(node("Relu", &[&c], &r, vec![]));
        let pool = [arch.pools[k].0 as i64, arch.pools[k].1 as i64];
        nodes.push(node("MaxPool", &[&r], &p, vec![ints_attr("kernel_shape", &pool), ints_attr("strides", &pool)]));
        prev = p;
    }
    inits.push(pb::TensorProto {
        name: "axes".into(),
        dims: vec![1],
        data_type: pb::tensor_proto::DataType::Int64 as i32,
        raw_data: 1i64.to_le_bytes().to_vec(),
        ..Default::default()
    });
    inits.push(tensor("eps", &[], &[1e-12]));
    nodes.push(node("Flatten", &[&prev], "flat", vec![int_attr("axis", 1)]));
    let flat = if arch.center {
        nodes.push(node("ReduceMean", &["flat"], "flat_mean", vec![ints_attr("axes", &[1])]));
        nodes.push(node("Sub", &["flat", "flat_mean"], "centred", vec![]));
        "centred"
    } else {
        "flat"
    };
    nodes.push(node("Mul", &[flat, flat], "squares", vec![]));
    nodes.push(node("ReduceSum", &["squares", "axes"], "sum_squares", vec![int_attr("keepdims", 1)]));
    nodes.push(node("Add", &["sum_squares", "eps"], "sum_squares_eps", vec![]));
    nodes.push(node("Sqrt", &["sum_squares_eps"], "norm", vec![]));
    nodes.push(node("Div", &[flat, "norm"], "descriptor", vec![]));
    let graph = pb::GraphProto {
        name: "mmplace_spatial_encoder".into(),
        node: nodes,
        initializer: inits,
        input: vec![value_info("heatmap", &[None, Some(1), Some(arch.angle_bins), Some(arch.range_bins)])],
        output: vec![value_info("descriptor", &[None, Some(arch.descriptor_dim())])],
        ..Default::default()
    };
    let model = pb::ModelProto {
        ir_version: 8,
        opset_import: vec![pb::OperatorSetIdProto { domain: String::new(), version: 13 }],
        producer_name: "mmplace".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        graph: Some(graph),
        ..Default::default()
    };
    Ok(model.encode_to_vec())
}
