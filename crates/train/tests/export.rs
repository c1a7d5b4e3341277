//! The trained network leaves as ONNX that tract runs with the same numbers, and training
//! state survives a checkpoint round trip.

#![allow(clippy::unwrap_used)]

use burn::tensor::Device;
use mmplace_model::Encoder;
use mmplace_model::onnx_writer::{Architecture, ConvWeights, InputScale, encoder_onnx, random_weights};
use mmplace_train::trainer::sgd_update;
use mmplace_train::{TrainConfig, TrainState, network};

fn inputs(arch: &Architecture, n: usize) -> Vec<Vec<f32>> {
    let per = arch.angle_bins * arch.range_bins;
    (0..n).map(|k| (0..per).map(|i| (((i * 31 + k * 977) % 1009) as f32 / 1009.0).powi(3)).collect()).collect()
}

#[test]
fn burn_forward_and_tract_agree_on_the_exported_model() {
    for input_scale in [InputScale::LogOverMean, InputScale::Linear] {
        let arch = Architecture { input_scale, ..Architecture::default_cpu() };
        let weights = random_weights(&arch, 7);
        let encoder = Encoder::from_onnx_bytes(&encoder_onnx(&arch, &weights).unwrap()).unwrap();
        let xs = inputs(&arch, 3);
        let refs: Vec<&[f32]> = xs.iter().map(|v| v.as_slice()).collect();
        let burn = network::embed(&arch, &weights, &refs, 3, &Device::flex()).unwrap();
        let flat: Vec<f32> = xs.concat();
        let tract = encoder.embed_batch(&flat, 3).unwrap();
        assert_eq!(burn.len(), tract.len());
        let worst = burn.iter().zip(&tract).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-4, "{input_scale:?}: largest difference {worst}");
        // And the descriptors are not trivially equal across inputs.
        let d = arch.descriptor_dim();
        assert!(burn[..d].iter().zip(&burn[d..2 * d]).any(|(a, b)| (a - b).abs() > 1e-3));
    }
}

#[test]
fn sgd_matches_pytorch_update_rule() {
    // Two steps by hand, PyTorch SGD(lr=0.1, momentum=0.9, weight_decay=0.01, dampening=0):
    // step 1: d = g + wd·w = 0.5 + 0.01·1 = 0.51; v = 0.51; w = 1 − 0.051 = 0.949
    // step 2: d = 0.5 + 0.00949 = 0.50949; v = 0.9·0.51 + 0.50949 = 0.96849; w = 0.949 − 0.096849
    let mut w = vec![ConvWeights { weight: vec![1.0], bias: vec![0.0] }];
    let mut v = vec![ConvWeights { weight: vec![0.0], bias: vec![0.0] }];
    let g = vec![ConvWeights { weight: vec![1.0], bias: vec![2.0] }];
    sgd_update(&mut w, &mut v, &g, 0.5, 0.1, 0.9, 0.01);
    assert!((w[0].weight[0] - 0.949).abs() < 1e-6);
    assert!((w[0].bias[0] - -0.1).abs() < 1e-6);
    sgd_update(&mut w, &mut v, &g, 0.5, 0.1, 0.9, 0.01);
    assert!((v[0].weight[0] - 0.96849).abs() < 1e-6, "{}", v[0].weight[0]);
    assert!((w[0].weight[0] - (0.949 - 0.096849)).abs() < 1e-6);
}

#[test]
fn checkpoints_round_trip_and_corruption_is_refused() {
    let arch = Architecture {
        angle_bins: 8,
        range_bins: 16,
        channels: vec![2, 3],
        pools: vec![(2, 2); 2],
        input_scale: InputScale::Linear,
        center: false,
    };
    let mut state = TrainState::new(TrainConfig::paper(&arch));
    state.epochs_done = 3;
    state.hard_negatives = vec![vec![1, 2, 3], vec![]];
    state.momentum[1].weight[4] = 0.25;
    state.best = Some(mmplace_train::checkpoint::Best {
        epoch: 2,
        validation_recall_at_1: 0.5,
        weights: random_weights(&arch, 99),
    });
    let bytes = state.to_bytes().unwrap();
    assert_eq!(TrainState::from_bytes(&bytes).unwrap(), state);

    let err = |b: &[u8]| TrainState::from_bytes(b).unwrap_err().to_string();
    assert!(err(&bytes[..bytes.len() - 9]).contains("checksum"));
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 2] ^= 0x10;
    assert!(err(&flipped).contains("checksum"));
    assert!(err(b"PK\x03\x04 not a checkpoint at all").contains("bad magic"));
    assert!(err(&[]).contains("bad magic"));
}

#[test]
fn learning_rate_halves_every_five_epochs() {
    let c = TrainConfig::paper(&Architecture::default_cpu());
    let lr: Vec<f64> = [0, 4, 5, 9, 10, 49].iter().map(|&e| c.learning_rate_at(e)).collect();
    let want = [0.01, 0.01, 0.005, 0.005, 0.0025, 0.01 * 0.5f64.powi(9)];
    for (a, b) in lr.iter().zip(want) {
        assert!((a - b).abs() < 1e-15, "{lr:?}");
    }
}
