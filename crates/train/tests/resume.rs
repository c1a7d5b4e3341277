//! A run stopped after any epoch and resumed from its checkpoint bytes ends bit-identical to
//! the uninterrupted run (fixed seeds, two worker threads).

#![allow(clippy::unwrap_used)]

use mmplace_model::onnx_writer::{Architecture, InputScale};
use mmplace_train::{Frames, MiningConfig, TrainConfig, TrainState, TrainingSet, run_epoch};

fn arch() -> Architecture {
    Architecture {
        angle_bins: 8,
        range_bins: 16,
        channels: vec![3, 4],
        pools: vec![(2, 2); 2],
        input_scale: InputScale::Linear,
        center: false,
    }
}

/// Frames 1 m apart along x whose heatmaps carry two bright cells that move with position.
fn frames(n: usize, offset: f64, seed: u64) -> Frames {
    let per = 8 * 16;
    let mut s = seed;
    let mut noise = move || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((s >> 40) as f32) / (1u64 << 24) as f32
    };
    let positions: Vec<[f64; 2]> = (0..n).map(|i| [i as f64 + offset, 0.0]).collect();
    let inputs = positions
        .iter()
        .map(|p| {
            let mut x: Vec<f32> = (0..per).map(|_| 0.1 * noise()).collect();
            let k = p[0] as usize;
            x[(k * 7) % per] = 1.0;
            x[(k * 13 + 5) % per] = 0.8;
            x
        })
        .collect();
    Frames { positions, inputs }
}

fn data() -> TrainingSet {
    TrainingSet {
        database: frames(60, 0.0, 1),
        train_queries: frames(60, 0.3, 2),
        validation_queries: frames(60, 0.6, 3),
        held_out: vec![],
    }
}

fn config() -> TrainConfig {
    let mut c = TrainConfig::paper(&arch());
    c.epochs = 3;
    c.batch_triplets = 4;
    c.workers = 2;
    c.mining = MiningConfig { candidates: 20, negatives: 3, ..MiningConfig::default() };
    c
}

fn same(a: &TrainState, b: &TrainState) {
    assert_eq!(a.weights, b.weights);
    assert_eq!(a.momentum, b.momentum);
    assert_eq!(a.hard_negatives, b.hard_negatives);
    assert_eq!(a.best.as_ref().map(|x| x.epoch), b.best.as_ref().map(|x| x.epoch));
    let key =
        |s: &TrainState| s.history.iter().map(|r| (r.loss, r.triplets, r.validation_recall_at_1)).collect::<Vec<_>>();
    assert_eq!(key(a), key(b));
}

#[test]
fn resuming_from_a_checkpoint_reproduces_the_uninterrupted_run() {
    let data = data();
    let mut straight = TrainState::new(config());
    for _ in 0..3 {
        run_epoch(&mut straight, &data, &mut |_| {}).unwrap();
    }
    let mut first = TrainState::new(config());
    run_epoch(&mut first, &data, &mut |_| {}).unwrap();
    let mut resumed = TrainState::from_bytes(&first.to_bytes().unwrap()).unwrap();
    assert_eq!(resumed.epochs_done, 1);
    for _ in 0..2 {
        run_epoch(&mut resumed, &data, &mut |_| {}).unwrap();
    }
    same(&straight, &resumed);
    assert_eq!(straight.epochs_done, 3);
    assert!(straight.history.iter().all(|r| r.triplets > 0), "{:?}", straight.history);
    // Training moved the weights.
    assert_ne!(straight.weights, TrainState::new(config()).weights);
}

#[test]
fn mismatched_inputs_are_refused_before_training() {
    let mut d = data();
    d.validation_queries.inputs[5].pop();
    let mut state = TrainState::new(config());
    let err = run_epoch(&mut state, &d, &mut |_| {}).unwrap_err().to_string();
    assert_eq!(err, "training data: validation frame 5 has 127 values; the 8×16 encoder takes 128");
    assert_eq!(state.epochs_done, 0);
}

#[test]
fn augmented_and_log_scaled_runs_are_reproducible_and_differ_from_plain_ones() {
    use mmplace_train::Augment;
    let data = data();
    let run = |c: TrainConfig| {
        let mut s = TrainState::new(c);
        for _ in 0..2 {
            run_epoch(&mut s, &data, &mut |_| {}).unwrap();
        }
        s
    };
    let mut shifted = config();
    shifted.augment = Augment { angle_rows: 1, range_bins: 2 };
    shifted.arch.input_scale = InputScale::LogOverMean.into();
    let (a, b) = (run(shifted.clone()), run(shifted.clone()));
    same(&a, &b);
    // Every epoch reports its margin violations: at most `negatives` per triplet, at least one.
    for r in &a.history {
        assert!(r.violating_negatives >= r.triplets && r.violating_negatives <= 3 * r.triplets, "{r:?}");
    }
    // The shifts (and the scale) change what the network is trained on.
    let mut unshifted = shifted;
    unshifted.augment = Augment::default();
    assert_ne!(run(unshifted).weights, a.weights);
}
