//! `mmplace`: the command line for heatmaps from radar captures (and, as the project grows,
//! simulation, training, evaluation and benchmarks). A thin adapter: files, progress bars and
//! argument parsing live here; every computation lives in the library crates.

mod clouds;
mod commands;
mod output;
mod pipeline;
mod radar_input;

use clap::{Parser, Subcommand};

/// Radar place recognition from single-chip mmWave radar IF data.
#[derive(Debug, Parser)]
#[command(name = "mmplace", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Range–azimuth heatmaps (paper Eq. 3) from a DCA1000 raw capture.
    Heatmap(commands::heatmap::HeatmapArgs),
    /// 2-D point clouds of a raw capture (CA-CFAR, as the point-cloud baselines see it).
    Pointcloud(commands::pointcloud::PointCloudCommandArgs),
    /// Read a radar configuration (TI .cfg or JSON) and print it with its derived values.
    RadarConfig(commands::radar_config::RadarConfigArgs),
    /// Simulate one sequence: DCA1000 capture, .cfg, poses, turntable log (and previews).
    Simulate(commands::simulate::SimulateArgs),
    /// Generate the synthetic milliSonic-style benchmark (mini or standard preset).
    Dataset(commands::simulate::DatasetArgs),
    /// Train the spatial encoder (triplet loss, hard negatives) and export it as ONNX.
    #[cfg(feature = "train")]
    Train(commands::train::TrainArgs),
    /// The paper's evaluation: recall@N, max F1, PR curve and recall by offset, per sequence.
    Eval(commands::eval::EvalArgs),
    /// Map files: build one from a capture or heatmaps with poses; export one as NumPy arrays.
    #[command(subcommand)]
    Index(commands::map::IndexCommand),
    /// Encoder files: combine several into one ensemble model.
    #[command(subcommand)]
    Model(commands::model::ModelCommand),
    /// Match every frame of a capture (or heatmaps) against a map; JSON lines on stdout.
    Query(commands::map::QueryArgs),
    /// Bytes on stdin (DCA1000 frames or the TI demo's UART stream) → one JSON line per frame.
    Stream(commands::stream::StreamArgs),
    /// The whole pipeline on the simulated mini benchmark with the shipped model (no download).
    Demo(commands::demo::DemoArgs),
    /// Timings: encoder inference per frame (batch 1, one thread).
    #[command(subcommand)]
    Bench(commands::bench::BenchCommand),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Heatmap(args) => commands::heatmap::run(args),
        Command::Pointcloud(args) => commands::pointcloud::run(args),
        Command::RadarConfig(args) => commands::radar_config::run(args),
        Command::Simulate(args) => commands::simulate::run_simulate(args),
        Command::Dataset(args) => commands::simulate::run_dataset(args),
        #[cfg(feature = "train")]
        Command::Train(args) => commands::train::run(args),
        Command::Eval(args) => commands::eval::run(args),
        Command::Index(commands::map::IndexCommand::Build(args)) => commands::map::run_build(args),
        Command::Index(commands::map::IndexCommand::Export(args)) => commands::map::run_export(args),
        Command::Model(commands::model::ModelCommand::Concat(args)) => commands::model::run_concat(args),
        Command::Query(args) => commands::map::run_query(args),
        Command::Stream(args) => commands::stream::run(args),
        Command::Demo(args) => commands::demo::run(args),
        Command::Bench(command) => commands::bench::run(command),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            if cfg!(target_os = "wasi") && not_found(&e) {
                // WASI gives a module no file system but the preopened directories, and a path
                // outside them reads as missing.
                eprintln!(
                    "note: under wasmtime the module sees only the directories given with --dir \
                     (`wasmtime run --dir maps mmplace.wasm … --map maps/route.mmpmap`)"
                );
            }
            std::process::ExitCode::FAILURE
        }
    }
}

/// Whether a file was not found somewhere in the error's chain.
fn not_found(e: &anyhow::Error) -> bool {
    e.chain().filter_map(|c| c.downcast_ref::<std::io::Error>()).any(|io| io.kind() == std::io::ErrorKind::NotFound)
}
