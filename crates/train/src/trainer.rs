//! The epoch loop: feature cache, mining, triplet gradients on worker threads, SGD, validation.

use std::time::Instant;

use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};
use mmplace_model::onnx_writer::{Architecture, ConvWeights, InputScale};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::mining::{self, MiningConfig, Triplet};
use crate::network::{self, to_vec};
use crate::{TrainError, TrainState};

/// Hyper-parameters. Defaults are the paper's; the authors' code differs in weight decay (1e-6)
/// and batch (8 triplets).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// The encoder's shape.
    pub arch: ArchSpec,
    /// Epochs to run in all (a resumed run goes on up to this).
    pub epochs: usize,
    /// Triplets per optimiser step (gradients summed over them, divided by their negatives).
    pub batch_triplets: usize,
    /// Initial learning rate.
    pub learning_rate: f64,
    /// SGD momentum (dampening 0, as PyTorch).
    pub momentum: f64,
    /// L2 weight decay added to the gradient.
    pub weight_decay: f64,
    /// The learning rate is multiplied by `lr_gamma` every `lr_step_epochs`.
    pub lr_step_epochs: usize,
    /// See `lr_step_epochs`.
    pub lr_gamma: f64,
    /// Seed of the initial weights, the query order and the negative candidates.
    pub seed: u64,
    /// Mining parameters.
    pub mining: MiningConfig,
    /// Worker threads, each computing the gradients of whole triplets.
    pub workers: usize,
    /// Train on a random subset of this many queries per epoch (all when `None`).
    pub queries_per_epoch: Option<usize>,
    /// Random shifts of the training queries' inputs (none by default).
    #[serde(default)]
    pub augment: Augment,
}

/// Shifts of each training query's input, drawn afresh per query and epoch: a rotation of the
/// radar moves the scene along the angle axis (exactly so only near boresight: the rows are
/// uniform in sin θ) and a lateral offset moves near objects in range. The positive and the
/// negatives stay as recorded. Cells shifted in repeat the edge row or column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Augment {
    /// Largest shift along angle, in input rows (either way).
    pub angle_rows: usize,
    /// Largest shift along range, in input bins (either way).
    pub range_bins: usize,
}

impl Augment {
    /// Whether it changes anything.
    pub fn is_none(&self) -> bool {
        self.angle_rows == 0 && self.range_bins == 0
    }

    /// `input` (`angle_bins × range_bins`, row-major) shifted by `da` rows and `dr` bins.
    pub fn shifted(input: &[f32], angle_bins: usize, range_bins: usize, da: isize, dr: isize) -> Vec<f32> {
        let clamp = |i: isize, n: usize| i.clamp(0, n as isize - 1) as usize;
        let mut out = Vec::with_capacity(input.len());
        for a in 0..angle_bins {
            let row = &input[clamp(a as isize - da, angle_bins) * range_bins..][..range_bins];
            out.extend((0..range_bins).map(|r| row[clamp(r as isize - dr, range_bins)]));
        }
        out
    }

    /// The shifts (angle rows, range bins) of `query` in 0-based `epoch`.
    fn draw(&self, seed: u64, epoch: usize, query: usize) -> (isize, isize) {
        use rand::Rng;
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xA076_1D64_78BD_642F ^ ((epoch as u64) << 40) ^ query as u64);
        let (a, r) = (self.angle_rows as i64, self.range_bins as i64);
        (rng.random_range(-a..=a) as isize, rng.random_range(-r..=r) as isize)
    }
}

/// Serializable copy of [`Architecture`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ArchSpec {
    /// Input rows.
    pub angle_bins: usize,
    /// Input columns.
    pub range_bins: usize,
    /// Channels per block.
    pub channels: Vec<usize>,
    /// Pool (angle, range) of each block.
    pub pools: Vec<(usize, usize)>,
    /// The input scaling inside the graph (checkpoints written before it existed were linear).
    #[serde(default)]
    pub input_scale: InputScaleSpec,
    /// Descriptors centred before the L2 norm.
    #[serde(default)]
    pub center: bool,
}

/// Serializable copy of [`InputScale`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InputScaleSpec {
    /// [`InputScale::Linear`].
    #[default]
    Linear,
    /// [`InputScale::LogOverMean`].
    LogOverMean,
}

impl From<InputScale> for InputScaleSpec {
    fn from(s: InputScale) -> Self {
        match s {
            InputScale::Linear => InputScaleSpec::Linear,
            InputScale::LogOverMean => InputScaleSpec::LogOverMean,
        }
    }
}

impl From<InputScaleSpec> for InputScale {
    fn from(s: InputScaleSpec) -> Self {
        match s {
            InputScaleSpec::Linear => InputScale::Linear,
            InputScaleSpec::LogOverMean => InputScale::LogOverMean,
        }
    }
}

impl From<&Architecture> for ArchSpec {
    fn from(a: &Architecture) -> Self {
        ArchSpec {
            angle_bins: a.angle_bins,
            range_bins: a.range_bins,
            channels: a.channels.clone(),
            pools: a.pools.clone(),
            input_scale: a.input_scale.into(),
            center: a.center,
        }
    }
}

impl From<&ArchSpec> for Architecture {
    fn from(a: &ArchSpec) -> Self {
        Architecture {
            angle_bins: a.angle_bins,
            range_bins: a.range_bins,
            channels: a.channels.clone(),
            pools: a.pools.clone(),
            input_scale: a.input_scale.into(),
            center: a.center,
        }
    }
}

impl TrainConfig {
    /// The paper's settings for `arch`.
    pub fn paper(arch: &Architecture) -> Self {
        TrainConfig {
            arch: arch.into(),
            epochs: 50,
            batch_triplets: 16,
            learning_rate: 0.01,
            momentum: 0.9,
            weight_decay: 1e-3,
            lr_step_epochs: 5,
            lr_gamma: 0.5,
            seed: 2024,
            mining: MiningConfig::default(),
            workers: 2,
            queries_per_epoch: None,
            augment: Augment::default(),
        }
    }

    /// Learning rate of (0-based) `epoch`.
    pub fn learning_rate_at(&self, epoch: usize) -> f64 {
        self.learning_rate * self.lr_gamma.powi((epoch / self.lr_step_epochs.max(1)) as i32)
    }
}

/// Frames with their x–y positions and model inputs (`A·R` values each, max-normalised).
#[derive(Debug, Clone, Default)]
pub struct Frames {
    /// Positions (m).
    pub positions: Vec<[f64; 2]>,
    /// Model inputs.
    pub inputs: Vec<Vec<f32>>,
}

impl Frames {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    fn input_refs(&self) -> Vec<&[f32]> {
        self.inputs.iter().map(|v| v.as_slice()).collect()
    }
}

/// The paper's split of a training sequence.
#[derive(Debug, Clone, Default)]
pub struct TrainingSet {
    /// The map (mining database and validation database).
    pub database: Frames,
    /// Queries trained on.
    pub train_queries: Frames,
    /// Queries for model selection (against `database`).
    pub validation_queries: Frames,
    /// Held-out worlds for model selection: when there are any, the best epoch is the one with
    /// the best mean recall@1 over them, not over the training world's own validation pass
    /// (which cannot see features specialising to the training world).
    pub held_out: Vec<HeldOut>,
}

/// A validation world the training never sees: its own map and queries.
#[derive(Debug, Clone, Default)]
pub struct HeldOut {
    /// Name shown in reports.
    pub name: String,
    /// Its map.
    pub database: Frames,
    /// Its queries.
    pub queries: Frames,
}

impl TrainingSet {
    fn check(&self, arch: &Architecture) -> Result<(), TrainError> {
        let per = arch.angle_bins * arch.range_bins;
        let mut parts = vec![
            ("database".to_string(), &self.database),
            ("train queries".to_string(), &self.train_queries),
            ("validation".to_string(), &self.validation_queries),
        ];
        for h in &self.held_out {
            parts.push((format!("held-out {} map", h.name), &h.database));
            parts.push((format!("held-out {} queries", h.name), &h.queries));
        }
        for (name, f) in parts {
            if f.is_empty() {
                return Err(TrainError::Data(format!("no {name} frames")));
            }
            if f.inputs.len() != f.positions.len() {
                return Err(TrainError::Data(format!("{name}: {} inputs for {} positions", f.inputs.len(), f.len())));
            }
            if let Some(i) = f.inputs.iter().position(|x| x.len() != per) {
                return Err(TrainError::Data(format!(
                    "{name} frame {i} has {} values; the {}×{} encoder takes {per}",
                    f.inputs[i].len(),
                    arch.angle_bins,
                    arch.range_bins
                )));
            }
        }
        Ok(())
    }
}

/// What one epoch did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochReport {
    /// 1-based epoch number.
    pub epoch: usize,
    /// Learning rate used.
    pub learning_rate: f64,
    /// Mean batch loss (sum of hinge terms over the batch's negatives).
    pub loss: f64,
    /// Triplets trained on.
    pub triplets: usize,
    /// Queries skipped (no positive, or no violating negative).
    pub skipped: usize,
    /// Negatives that violated the margin, summed over the triplets (at most 10 per triplet).
    #[serde(default)]
    pub violating_negatives: usize,
    /// Validation recall@1 after the epoch: the selection score (the held-out worlds' mean
    /// when there are any, else the training world's validation pass).
    pub validation_recall_at_1: f64,
    /// The training world's own validation pass, when held-out worlds did the selecting.
    #[serde(default)]
    pub in_world_recall_at_1: Option<f64>,
    /// Recall@1 on each held-out world, by name.
    #[serde(default)]
    pub held_out_recall_at_1: Vec<(String, f64)>,
    /// Seconds computing the feature cache (database and queries).
    pub cache_seconds: f64,
    /// Seconds computing gradients and stepping.
    pub train_seconds: f64,
    /// Seconds for validation.
    pub validation_seconds: f64,
}

impl EpochReport {
    /// Training throughput.
    pub fn triplets_per_second(&self) -> f64 {
        self.triplets as f64 / self.train_seconds.max(1e-9)
    }
}

/// Progress events for a bar.
#[derive(Debug, Clone)]
pub enum Event<'a> {
    /// A stage of `total` steps begins.
    Stage {
        /// 1-based epoch.
        epoch: usize,
        /// What the stage does.
        what: &'static str,
        /// Steps in it.
        total: usize,
    },
    /// `n` more steps done; `loss` is the last batch loss while training.
    Advance {
        /// Steps done since the last event.
        n: usize,
        /// Last batch loss.
        loss: Option<f64>,
    },
    /// The epoch is over.
    EpochDone(&'a EpochReport),
}

const EMBED_BATCH: usize = 16;

/// Descriptors of `inputs` with `weights`, split over `workers` threads.
pub fn embed_parallel(
    arch: &Architecture,
    weights: &[ConvWeights],
    inputs: &[&[f32]],
    workers: usize,
) -> Result<Vec<f32>, TrainError> {
    let dim = arch.descriptor_dim();
    let chunk = inputs.len().div_ceil(workers.max(1)).max(1);
    let parts: Vec<Result<Vec<f32>, TrainError>> = std::thread::scope(|s| {
        let handles: Vec<_> = inputs
            .chunks(chunk)
            .map(|part| {
                s.spawn(move || {
                    let device = Device::flex();
                    let mut out = Vec::with_capacity(part.len() * dim);
                    for piece in part.chunks(EMBED_BATCH) {
                        out.extend(network::embed(arch, weights, piece, EMBED_BATCH, &device)?);
                    }
                    Ok(out)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|_| Err(TrainError::Backend("an embedding thread panicked".into()))))
            .collect()
    });
    let mut out = Vec::with_capacity(inputs.len() * dim);
    for p in parts {
        out.extend(p?);
    }
    Ok(out)
}

/// [`embed_parallel`] in slices, with an event after each.
fn embed_with_progress(
    arch: &Architecture,
    weights: &[ConvWeights],
    inputs: &[&[f32]],
    workers: usize,
    events: &mut dyn FnMut(Event),
) -> Result<Vec<f32>, TrainError> {
    let mut out = Vec::with_capacity(inputs.len() * arch.descriptor_dim());
    for slice in inputs.chunks(EMBED_BATCH * 8 * workers.max(1)) {
        out.extend(embed_parallel(arch, weights, slice, workers)?);
        events(Event::Advance { n: slice.len(), loss: None });
    }
    Ok(out)
}

/// Recall@1 of `queries` against `database` descriptors: the top match within the positive
/// radius; a query with no database frame within it counts as a failure.
pub fn validation_recall_at_1(
    database: &[f32],
    database_positions: &[[f64; 2]],
    queries: &[f32],
    query_positions: &[[f64; 2]],
    dim: usize,
    radius_m: f64,
) -> f64 {
    if query_positions.is_empty() {
        return 0.0;
    }
    let hits = query_positions
        .iter()
        .enumerate()
        .filter(|&(q, &qp)| {
            let qf = &queries[q * dim..(q + 1) * dim];
            let best = (0..database_positions.len())
                .map(|i| (i, mining::feature_distance(qf, &database[i * dim..(i + 1) * dim])))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            best.is_some_and(|(i, _)| {
                let p = database_positions[i];
                ((p[0] - qp[0]).powi(2) + (p[1] - qp[1]).powi(2)).sqrt() <= radius_m
            })
        })
        .count();
    hits as f64 / query_positions.len() as f64
}

/// The summed triplet hinge loss of one triplet's descriptors `[1 + 1 + K, D]` (query,
/// positive, negatives), as PyTorch's `TripletMarginLoss(p=2, eps=1e-6, reduction='sum')`.
pub fn triplet_loss(descriptors: Tensor<2>, margin: f32) -> Tensor<1> {
    let [n, _] = descriptors.dims();
    let q = descriptors.clone().narrow(0, 0, 1);
    let p = descriptors.clone().narrow(0, 1, 1);
    let negatives = descriptors.narrow(0, 2, n - 2);
    let distance = |a: Tensor<2>, b: Tensor<2>| (a - b).add_scalar(1e-6).powi_scalar(2).sum_dim(1).sqrt();
    let d_pos = distance(q.clone(), p);
    let d_neg = distance(q, negatives);
    relu(d_pos - d_neg + margin).sum()
}

/// Loss and parameter gradients of one triplet (`inputs` = query, positive, negatives).
pub fn triplet_gradient(
    arch: &Architecture,
    weights: &[ConvWeights],
    inputs: &[&[f32]],
    margin: f32,
) -> Result<(f64, Vec<ConvWeights>), TrainError> {
    let device = Device::flex().autodiff();
    let blocks = network::block_tensors(arch, weights, &device, true)?;
    let per = arch.angle_bins * arch.range_bins;
    let mut flat = Vec::with_capacity(inputs.len() * per);
    inputs.iter().for_each(|x| flat.extend_from_slice(x));
    let x = Tensor::<4>::from_data(TensorData::new(flat, [inputs.len(), 1, arch.angle_bins, arch.range_bins]), &device);
    let loss = triplet_loss(network::forward(arch, &blocks, x), margin);
    let grads = loss.backward();
    let value = f64::from(to_vec(loss.into_data())?.first().copied().unwrap_or(f32::NAN));
    let grad_of = |t: Option<Vec<f32>>, n: usize| t.unwrap_or_else(|| vec![0.0; n]);
    let mut out = Vec::with_capacity(blocks.len());
    for (b, w) in blocks.iter().zip(weights) {
        let gw = b.weight.grad(&grads).map(|g| to_vec(g.into_data())).transpose()?;
        let gb = b.bias.grad(&grads).map(|g| to_vec(g.into_data())).transpose()?;
        out.push(ConvWeights { weight: grad_of(gw, w.weight.len()), bias: grad_of(gb, w.bias.len()) });
    }
    Ok((value, out))
}

fn add_into(acc: &mut [ConvWeights], g: &[ConvWeights]) {
    for (a, b) in acc.iter_mut().zip(g) {
        a.weight.iter_mut().zip(&b.weight).for_each(|(x, y)| *x += y);
        a.bias.iter_mut().zip(&b.bias).for_each(|(x, y)| *x += y);
    }
}

fn zeros_like(w: &[ConvWeights]) -> Vec<ConvWeights> {
    w.iter().map(|b| ConvWeights { weight: vec![0.0; b.weight.len()], bias: vec![0.0; b.bias.len()] }).collect()
}

/// PyTorch's SGD step (dampening 0) over every parameter:
/// d = g·scale + wd·w; v ← μ·v + d; w ← w − lr·v.
pub fn sgd_update(
    weights: &mut [ConvWeights],
    momentum: &mut [ConvWeights],
    grads: &[ConvWeights],
    scale: f32,
    lr: f64,
    mu: f64,
    weight_decay: f64,
) {
    let (mu, wd, lr) = (mu as f32, weight_decay as f32, lr as f32);
    for ((w, v), g) in weights.iter_mut().zip(momentum.iter_mut()).zip(grads) {
        let params = w.weight.iter_mut().chain(w.bias.iter_mut());
        let buffers = v.weight.iter_mut().chain(v.bias.iter_mut());
        for ((wi, vi), gi) in params.zip(buffers).zip(g.weight.iter().chain(g.bias.iter())) {
            let d = gi * scale + wd * *wi;
            *vi = mu * *vi + d;
            *wi -= lr * *vi;
        }
    }
}

/// Gradients (summed) and loss (summed) of `triplets`, over `workers` threads.
fn batch_gradient(
    state: &TrainState,
    data: &TrainingSet,
    triplets: &[Triplet],
) -> Result<(f64, Vec<ConvWeights>), TrainError> {
    let arch = Architecture::from(&state.config.arch);
    let workers = state.config.workers.clamp(1, triplets.len().max(1));
    let margin = state.config.mining.margin;
    let (augment, seed, epoch) = (state.config.augment, state.config.seed, state.epochs_done);
    // Worker w takes triplets w, w + workers, …, and the sums are added in worker order: the
    // same seed and worker count give bit-identical weights, however the threads are scheduled.
    let results: Vec<Result<(f64, Vec<ConvWeights>), TrainError>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..workers)
            .map(|w| {
                let arch = &arch;
                s.spawn(move || {
                    let mut sum = zeros_like(&state.weights);
                    let mut loss = 0.0;
                    for t in triplets.iter().skip(w).step_by(workers) {
                        let query = data.train_queries.inputs[t.query].as_slice();
                        let shifted = (!augment.is_none()).then(|| {
                            let (da, dr) = augment.draw(seed, epoch, t.query);
                            Augment::shifted(query, arch.angle_bins, arch.range_bins, da, dr)
                        });
                        let mut inputs: Vec<&[f32]> =
                            vec![shifted.as_deref().unwrap_or(query), data.database.inputs[t.positive].as_slice()];
                        inputs.extend(t.negatives.iter().map(|&n| data.database.inputs[n].as_slice()));
                        let (l, g) = triplet_gradient(arch, &state.weights, &inputs, margin)?;
                        loss += l;
                        add_into(&mut sum, &g);
                    }
                    Ok((loss, sum))
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|_| Err(TrainError::Backend("a training thread panicked".into()))))
            .collect()
    });
    let mut total = zeros_like(&state.weights);
    let mut loss = 0.0;
    for r in results {
        let (l, g) = r?;
        loss += l;
        add_into(&mut total, &g);
    }
    Ok((loss, total))
}

/// Train one epoch (the next one `state` has not done), validate, and keep the best weights.
pub fn run_epoch(
    state: &mut TrainState,
    data: &TrainingSet,
    events: &mut dyn FnMut(Event),
) -> Result<EpochReport, TrainError> {
    let arch = Architecture::from(&state.config.arch);
    data.check(&arch)?;
    let config = state.config.clone();
    let epoch = state.epochs_done;
    let dim = arch.descriptor_dim();
    if state.hard_negatives.len() != data.train_queries.len() {
        state.hard_negatives = vec![Vec::new(); data.train_queries.len()];
    }
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ (0x9E37_79B9 * (epoch as u64 + 1)));

    // Which queries this epoch, in which order.
    let mut order: Vec<usize> = (0..data.train_queries.len()).collect();
    order.shuffle(&mut rng);
    if let Some(n) = config.queries_per_epoch {
        order.truncate(n.max(1));
    }

    // Feature cache: the database and this epoch's queries, with the current weights.
    let t0 = Instant::now();
    let db_refs = data.database.input_refs();
    let query_refs: Vec<&[f32]> = order.iter().map(|&q| data.train_queries.inputs[q].as_slice()).collect();
    events(Event::Stage { epoch: epoch + 1, what: "feature cache", total: db_refs.len() + query_refs.len() });
    let db_features = embed_with_progress(&arch, &state.weights, &db_refs, config.workers, events)?;
    let query_features = embed_with_progress(&arch, &state.weights, &query_refs, config.workers, events)?;
    let cache_seconds = t0.elapsed().as_secs_f64();

    // Mining.
    let mut triplets = Vec::with_capacity(order.len());
    let mut skipped = 0;
    for (k, &q) in order.iter().enumerate() {
        let at = data.train_queries.positions[q];
        let positives = mining::within(&data.database.positions, at, config.mining.positive_radius_m);
        let pool = mining::beyond(&data.database.positions, at, config.mining.negative_radius_m);
        let previous: Vec<usize> = state.hard_negatives[q].iter().map(|&n| n as usize).collect();
        let qf = &query_features[k * dim..(k + 1) * dim];
        match mining::mine(&config.mining, q, qf, &db_features, dim, &positives, &pool, &previous, &mut rng) {
            Some(t) => {
                state.hard_negatives[q] = t.negatives.iter().map(|&n| n as u32).collect();
                triplets.push(t);
            }
            None => skipped += 1,
        }
    }

    // Gradient steps.
    let t1 = Instant::now();
    let lr = config.learning_rate_at(epoch);
    events(Event::Stage { epoch: epoch + 1, what: "training", total: triplets.len() });
    let mut losses = Vec::new();
    for batch in triplets.chunks(config.batch_triplets.max(1)) {
        let (loss, grads) = batch_gradient(state, data, batch)?;
        let negatives: usize = batch.iter().map(|t| t.negatives.len()).sum();
        let batch_loss = loss / negatives.max(1) as f64;
        if !batch_loss.is_finite() {
            return Err(TrainError::Diverged(format!("epoch {}: batch loss {batch_loss}", epoch + 1)));
        }
        let scale = 1.0 / negatives.max(1) as f32;
        sgd_update(&mut state.weights, &mut state.momentum, &grads, scale, lr, config.momentum, config.weight_decay);
        losses.push(batch_loss);
        events(Event::Advance { n: batch.len(), loss: Some(batch_loss) });
    }
    if state.weights.iter().any(|w| w.weight.iter().chain(&w.bias).any(|v| !v.is_finite())) {
        return Err(TrainError::Diverged(format!("epoch {}: weights are no longer finite", epoch + 1)));
    }
    let train_seconds = t1.elapsed().as_secs_f64();

    // Validation.
    let t2 = Instant::now();
    let val_refs = data.validation_queries.input_refs();
    events(Event::Stage { epoch: epoch + 1, what: "validation", total: db_refs.len() + val_refs.len() });
    let db_now = embed_with_progress(&arch, &state.weights, &db_refs, config.workers, events)?;
    let val_now = embed_with_progress(&arch, &state.weights, &val_refs, config.workers, events)?;
    let in_world = validation_recall_at_1(
        &db_now,
        &data.database.positions,
        &val_now,
        &data.validation_queries.positions,
        dim,
        config.mining.positive_radius_m,
    );
    let mut held_out = Vec::with_capacity(data.held_out.len());
    for h in &data.held_out {
        let (map_refs, query_refs) = (h.database.input_refs(), h.queries.input_refs());
        events(Event::Stage {
            epoch: epoch + 1,
            what: "held-out validation",
            total: map_refs.len() + query_refs.len(),
        });
        let map_now = embed_with_progress(&arch, &state.weights, &map_refs, config.workers, events)?;
        let queries_now = embed_with_progress(&arch, &state.weights, &query_refs, config.workers, events)?;
        let r = validation_recall_at_1(
            &map_now,
            &h.database.positions,
            &queries_now,
            &h.queries.positions,
            dim,
            config.mining.positive_radius_m,
        );
        held_out.push((h.name.clone(), r));
    }
    let recall = if held_out.is_empty() {
        in_world
    } else {
        held_out.iter().map(|(_, r)| r).sum::<f64>() / held_out.len() as f64
    };
    let report = EpochReport {
        epoch: epoch + 1,
        learning_rate: lr,
        loss: if losses.is_empty() { 0.0 } else { losses.iter().sum::<f64>() / losses.len() as f64 },
        triplets: triplets.len(),
        skipped,
        violating_negatives: triplets.iter().map(|t| t.negatives.len()).sum(),
        validation_recall_at_1: recall,
        in_world_recall_at_1: (!held_out.is_empty()).then_some(in_world),
        held_out_recall_at_1: held_out,
        cache_seconds,
        train_seconds,
        validation_seconds: t2.elapsed().as_secs_f64(),
    };
    if state.best.as_ref().is_none_or(|b| recall > b.validation_recall_at_1) {
        state.best = Some(crate::checkpoint::Best {
            epoch: epoch + 1,
            validation_recall_at_1: recall,
            weights: state.weights.clone(),
        });
    }
    state.epochs_done += 1;
    state.history.push(report.clone());
    events(Event::EpochDone(&report));
    Ok(report)
}
