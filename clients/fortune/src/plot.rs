//! `fortune plot`: the command line of [`fortune_lab::figures::plot_mission`].

use crate::lab_err;
use anyhow::Result;
use clap::{Args, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct PlotArgs {
    #[command(subcommand)]
    what: PlotWhat,
}

#[derive(Subcommand)]
enum PlotWhat {
    /// 3D paths (buildings, PoIs by type, collection points) and altitude over time of the four
    /// UAVs with the most collecting time in a mission record (`fortune mission -o RECORD`).
    Mission {
        /// Mission record (JSON) written by `fortune mission -o`.
        record: PathBuf,
        /// The scenario file the mission ran on (the record names it only).
        #[arg(long)]
        scenario: PathBuf,
        /// Output folder for paths_3d.{png,svg} and altitude.{png,svg}.
        #[arg(short, long)]
        out: PathBuf,
        /// How many UAVs to draw.
        #[arg(long, default_value_t = 4)]
        uavs: usize,
        /// Print the written files as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(a: PlotArgs) -> Result<ExitCode> {
    let PlotWhat::Mission {
        record,
        scenario,
        out,
        uavs,
        json,
    } = a.what;
    let report =
        fortune_lab::figures::plot_mission(&record, &scenario, &out, uavs).map_err(lab_err)?;
    for f in &report.figures {
        eprintln!("wrote {f}");
    }
    if json {
        println!("{}", serde_json::to_string(&report)?);
    }
    Ok(ExitCode::SUCCESS)
}
