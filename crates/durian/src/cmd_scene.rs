//! `durian scene`: the scene reference (`--explain`) and validation of a scene file (`check`).

use crate::cmd_run::load_resolved;
use crate::print_out;
use durian_core::scene::{IdRole, SCENE_REFERENCE};
use std::fmt::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `durian scene`.
#[derive(clap::Args, Debug)]
pub struct SceneArgs {
    /// Print every scene key with unit, default, allowed range and effect.
    #[arg(long)]
    pub explain: bool,
    /// Print the scene reference as the README's Markdown table.
    #[arg(long)]
    pub markdown: bool,
    /// A scene file to validate and resolve (prints N, the fine-tuned box and Δt).
    pub file: Option<PathBuf>,
    /// Override a scene key before checking (as in `durian run`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// Runs `durian scene`.
pub fn run(args: &SceneArgs) -> anyhow::Result<ExitCode> {
    if args.markdown {
        print_out(&durian_core::scene::reference_markdown())?;
    } else if args.explain || args.file.is_none() {
        let mut text = format!(
            "{:<20} {:<8} {:<28} {:<44} effect\n",
            "key", "unit", "default", "allowed"
        );
        for d in SCENE_REFERENCE {
            let _ = writeln!(
                text,
                "{:<20} {:<8} {:<28} {:<44} {}{}",
                d.key,
                d.unit,
                d.default,
                d.allowed,
                d.effect,
                if d.id == IdRole::Outside {
                    " (not part of the job id)"
                } else {
                    ""
                }
            );
        }
        print_out(&text)?;
    }
    if let Some(file) = &args.file {
        let resolved = load_resolved(file, &args.set)?;
        print_out(&format!(
            "{}: ok\n{resolved}\n{}\n",
            file.display(),
            serde_json::to_string_pretty(&resolved.to_flat_json())?
        ))?;
    }
    Ok(ExitCode::SUCCESS)
}
