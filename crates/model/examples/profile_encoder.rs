//! Where tract spends its time on the encoder: per-node times, batch 1, one thread, for the
//! plan variants the encoder could build (symbolic batch, batch fixed at 1, batch 1 with the
//! ReLU + max-pool rewrite of `mmplace_model::pool`, and with every block's conv fused into its
//! pool by `mmplace_model::conv_pool`: what the encoder runs on a CPU with AVX2 + FMA).
//!
//!   cargo run --release -p mmplace-model --example profile_encoder -- [default|paper|narrow] [--nodes]
//!
//! (`narrow`: the default architecture with 8 channels in every block.)

use mmplace_model::onnx_writer::{Architecture, encoder_onnx, random_weights};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use tract_onnx::prelude::*;

fn main() -> TractResult<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let paper = args.iter().any(|a| a == "paper");
    let show_nodes = args.iter().any(|a| a == "--nodes");
    let narrow = args.iter().any(|a| a == "narrow");
    let (which, arch) = if paper {
        ("paper", Architecture::paper())
    } else if narrow {
        ("narrow", Architecture { channels: vec![8, 8, 8, 8], ..Architecture::default_cpu() })
    } else {
        ("default", Architecture::default_cpu())
    };
    let bytes = encoder_onnx(&arch, &random_weights(&arch, 1))?;
    let per = arch.angle_bins * arch.range_bins;
    let x: Vec<f32> = (0..8 * per).map(|i| (i % 97) as f32 / 97.0).collect();
    let reps = if paper { 20 } else { 300 };
    let mut reference: Option<Vec<f32>> = None;
    for (label, batch, pools, first_conv) in [
        ("symbolic batch", None, false, false),
        ("batch 1", Some(1), false, false),
        ("batch 1 + pool rewrite", Some(1), true, false),
        ("batch 8 + pool rewrite", Some(8), true, false),
        ("batch 1 + pool + conv", Some(1), true, true),
    ] {
        let mut model = tract_onnx::onnx().model_for_read(&mut std::io::Cursor::new(&bytes))?;
        if let Some(n) = batch {
            model = model.with_input_fact(0, f32::fact([n, 1, arch.angle_bins, arch.range_bins]).into())?;
        }
        let mut typed = model.into_typed()?.into_decluttered()?;
        if pools {
            mmplace_model::pool::fuse_relu_max_pools(&mut typed)?;
        }
        if first_conv {
            mmplace_model::conv_pool::fuse_conv_relu_pools(&mut typed, usize::MAX)?;
        }
        let plan = typed.into_optimized()?.into_runnable()?;
        let n = batch.unwrap_or(1);
        let input = Tensor::from_shape(&[n, 1, arch.angle_bins, arch.range_bins], &x[..n * per])?;
        let out = plan.run(tvec!(input.clone().into()))?;
        let first: Vec<f32> =
            out[0].to_plain_array_view::<f32>()?.iter().take(arch.descriptor_dim()).copied().collect();
        let diff = reference
            .get_or_insert_with(|| first.clone())
            .iter()
            .zip(&first)
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        let mut state = plan.spawn()?;
        let mut per_node: BTreeMap<usize, (String, Duration)> = BTreeMap::new();
        for _ in 0..reps / n {
            state.run_plan_with_eval(tvec!(input.clone().into()), |ctx, st, node, inputs| {
                let t = Instant::now();
                let r = tract_onnx::tract_core::plan::eval(ctx, st, node, inputs);
                let e = per_node.entry(node.id).or_insert_with(|| {
                    // The op's own account of itself names the matmul kernel tract picked.
                    let info = node.op().info().unwrap_or_default().join("; ");
                    let info = if info.is_empty() { String::new() } else { format!("  [{info}]") };
                    (format!("{} {}{info}", node.name, node.op().name()), Duration::ZERO)
                });
                e.1 += t.elapsed();
                r
            })?;
        }
        let mut runs = Vec::new();
        for _ in 0..5 {
            let t = Instant::now();
            for _ in 0..reps / n {
                plan.run(tvec!(input.clone().into()))?;
            }
            runs.push(t.elapsed().as_secs_f64() * 1e3 / (reps / n * n) as f64);
        }
        runs.sort_by(f64::total_cmp);
        println!(
            "{which} {label:24}: median {:.3} ms/frame (min {:.3}, max {:.3}); max |Δ| vs first plan {diff:.2e}",
            runs[2], runs[0], runs[4]
        );
        if show_nodes {
            for (id, (name, d)) in &per_node {
                println!("  {id:3} {:8.3} ms  {name}", d.as_secs_f64() * 1e3 / (reps / n * n) as f64);
            }
        }
    }
    Ok(())
}
