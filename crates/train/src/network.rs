//! The spatial encoder as burn tensor operations, over plain weights.
//!
//! The weights live as plain `f32` vectors ([`ConvWeights`], the ONNX writer's type); a forward
//! pass lifts them into tensors on the device it runs on. That keeps the optimiser state, the
//! checkpoints, the gradient sums of several worker threads and the ONNX export free of any
//! framework type — burn supplies the kernels and the autodiff.

use burn::tensor::activation::relu;
use burn::tensor::module::{conv2d, max_pool2d};
use burn::tensor::ops::{ConvOptions, MaxPoolOptions};
use burn::tensor::{Device, Tensor, TensorData};
use mmplace_model::onnx_writer::{Architecture, ConvWeights, INPUT_MEAN_EPSILON, InputScale};

use crate::TrainError;

/// Added under the square root of the L2 norm; the ONNX writer uses the same value, so the
/// exported graph computes exactly this function.
pub const L2_EPSILON: f32 = 1e-12;

/// One block's parameters as tensors on some device.
pub struct BlockTensors {
    /// `[out, in, 3, 3]`.
    pub weight: Tensor<4>,
    /// `[out]`.
    pub bias: Tensor<1>,
}

/// Lift `weights` onto `device`; with `track` the tensors require gradients.
pub fn block_tensors(
    arch: &Architecture,
    weights: &[ConvWeights],
    device: &Device,
    track: bool,
) -> Result<Vec<BlockTensors>, TrainError> {
    check_weights(arch, weights)?;
    if arch.descriptor_dim() == 0 {
        return Err(TrainError::Weights(format!(
            "{} pools for {} blocks, or a {}×{} input that pools down to nothing",
            arch.pools.len(),
            arch.channels.len(),
            arch.angle_bins,
            arch.range_bins
        )));
    }
    Ok(weights
        .iter()
        .enumerate()
        .map(|(k, w)| {
            let (cin, cout) = (arch.in_channels(k), arch.channels[k]);
            let weight = Tensor::<4>::from_data(TensorData::new(w.weight.clone(), [cout, cin, 3, 3]), device);
            let bias = Tensor::<1>::from_data(TensorData::new(w.bias.clone(), [cout]), device);
            if track {
                BlockTensors { weight: weight.require_grad(), bias: bias.require_grad() }
            } else {
                BlockTensors { weight, bias }
            }
        })
        .collect())
}

/// Refuse weights that do not fit `arch`.
pub fn check_weights(arch: &Architecture, weights: &[ConvWeights]) -> Result<(), TrainError> {
    if weights.len() != arch.channels.len() {
        return Err(TrainError::Weights(format!(
            "{} blocks of weights for an architecture of {}",
            weights.len(),
            arch.channels.len()
        )));
    }
    for (k, w) in weights.iter().enumerate() {
        let (cin, cout) = (arch.in_channels(k), arch.channels[k]);
        if w.weight.len() != cout * cin * 9 || w.bias.len() != cout {
            return Err(TrainError::Weights(format!(
                "block {k}: {} kernel values and {} biases, expected {} and {cout}",
                w.weight.len(),
                w.bias.len(),
                cout * cin * 9
            )));
        }
    }
    Ok(())
}

/// The graph's input scaling ([`InputScale`]) on `[N, 1, A, R]`, as the ONNX writer lowers it.
pub fn scale_input(scale: InputScale, input: Tensor<4>) -> Tensor<4> {
    match scale {
        InputScale::Linear => input,
        InputScale::LogOverMean => {
            let [n, c, a, r] = input.dims();
            let mean = input.clone().reshape([n, c * a * r]).mean_dim(1).add_scalar(INPUT_MEAN_EPSILON);
            (input / mean.reshape([n, 1, 1, 1])).add_scalar(1.0).log()
        }
    }
}

/// Descriptors `[N, D]` of the inputs `[N, 1, A, R]`: the input scaling, the paper's blocks,
/// flatten, L2 norm.
pub fn forward(arch: &Architecture, blocks: &[BlockTensors], input: Tensor<4>) -> Tensor<2> {
    let conv = ConvOptions::new([1, 1], [1, 1], [1, 1], 1);
    let mut x = scale_input(arch.input_scale, input);
    for (b, &(pa, pr)) in blocks.iter().zip(&arch.pools) {
        x = conv2d(x, b.weight.clone(), Some(b.bias.clone()), conv.clone());
        x = max_pool2d(relu(x), MaxPoolOptions::new([pa, pr]));
    }
    let [n, c, a, r] = x.dims();
    let mut flat = x.reshape([n, c * a * r]);
    if arch.center {
        let mean = flat.clone().mean_dim(1);
        flat = flat - mean;
    }
    // x / sqrt(Σx² + ε): the form every exporter lowers (no clamp_min).
    let norm = flat.clone().powi_scalar(2).sum_dim(1).add_scalar(L2_EPSILON).sqrt();
    flat / norm
}

/// Run the encoder without gradients on `inputs` (`n·A·R` values), `batch` heatmaps at a time.
pub fn embed(
    arch: &Architecture,
    weights: &[ConvWeights],
    inputs: &[&[f32]],
    batch: usize,
    device: &Device,
) -> Result<Vec<f32>, TrainError> {
    let blocks = block_tensors(arch, weights, device, false)?;
    let per = arch.angle_bins * arch.range_bins;
    let mut out = Vec::with_capacity(inputs.len() * arch.descriptor_dim());
    for chunk in inputs.chunks(batch.max(1)) {
        let mut flat = Vec::with_capacity(chunk.len() * per);
        for x in chunk {
            if x.len() != per {
                return Err(TrainError::Data(format!("an input has {} values, expected {per}", x.len())));
            }
            flat.extend_from_slice(x);
        }
        let x =
            Tensor::<4>::from_data(TensorData::new(flat, [chunk.len(), 1, arch.angle_bins, arch.range_bins]), device);
        out.extend(to_vec(forward(arch, &blocks, x).into_data())?);
    }
    Ok(out)
}

/// A tensor's values as `f32`.
pub fn to_vec(data: TensorData) -> Result<Vec<f32>, TrainError> {
    data.try_to_vec::<f32>().map_err(|e| TrainError::Backend(format!("{e:?}")))
}
