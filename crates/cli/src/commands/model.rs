//! `mmplace model`: work on encoder files.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};

use mmplace_model::Encoder;
use mmplace_model::ensemble::concat_encoders;

use crate::output::write_bytes;

/// Subcommands of `mmplace model`.
#[derive(Debug, Subcommand)]
pub enum ModelCommand {
    /// Several encoders as one ONNX model: each runs on the same input, their descriptors end to
    /// end ÷ √M, so the distance between two frames is the mean of the members' distances.
    Concat(ConcatArgs),
}

/// Arguments of `mmplace model concat`.
#[derive(Debug, Args)]
pub struct ConcatArgs {
    /// A member encoder (ONNX); give two or more, in the order their descriptors are laid out.
    #[arg(long = "member", required = true)]
    members: Vec<PathBuf>,
    /// Where to write the combined model.
    #[arg(long)]
    out: PathBuf,
}

/// Run `mmplace model concat`.
pub fn run_concat(args: ConcatArgs) -> Result<()> {
    let members = args
        .members
        .iter()
        .map(|p| std::fs::read(p).with_context(|| format!("reading member {}", p.display())))
        .collect::<Result<Vec<_>>>()?;
    let slices: Vec<&[u8]> = members.iter().map(Vec::as_slice).collect();
    let bytes = concat_encoders(&slices).with_context(|| {
        let names: Vec<String> = args.members.iter().map(|p| p.display().to_string()).collect();
        format!("combining {}", names.join(", "))
    })?;
    let encoder = Encoder::from_onnx_bytes(&bytes).context("the combined model does not load")?;
    write_bytes(&args.out, &bytes)?;
    let c = encoder.contract();
    println!(
        "{}: {} members, input [{}, 1, {}, {}] → {}-d descriptors, {} bytes, {}",
        args.out.display(),
        members.len(),
        if c.batched { "N" } else { "1" },
        c.angle_bins,
        c.range_bins,
        c.descriptor_dim,
        bytes.len(),
        encoder.identity()
    );
    Ok(())
}
