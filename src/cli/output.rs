//! Where a report goes: a file or stdout, in the chosen format.

use super::args::{Color, Format, Global};
use crate::controller::metadata::{self, Controller};
use crate::results::Results;
use crate::run::session;
use anyhow::bail;
use anyhow::{Context, Result};
use std::io::IsTerminal;
use std::path::PathBuf;

/// Write the report in `format` to `output` (a human summary then goes to stdout) or stdout.
pub fn emit(
    g: &Global,
    results: &Results,
    format: Format,
    output: Option<&std::path::Path>,
) -> Result<()> {
    let to_stdout_tty = output.is_none() && std::io::stdout().is_terminal();
    let color = match g.color {
        Color::Always => true,
        Color::Never => false,
        Color::Auto => to_stdout_tty && std::env::var_os("NO_COLOR").is_none(),
    };
    let text = match format {
        Format::Human => results.to_human(color && output.is_none()),
        Format::Json => results.to_json(),
        Format::Junit => crate::report::junit::render(results),
        Format::Sarif => {
            let root = std::env::current_dir().context("cannot read the current directory")?;
            crate::report::sarif::render(results, &root)
        }
    };
    match output {
        Some(path) => {
            std::fs::write(path, &text)
                .with_context(|| format!("cannot write the report to {}", path.display()))?;
            if !g.quiet {
                print_out(&results.to_human(color && std::io::stdout().is_terminal()))?;
            }
        }
        None => print_out(&text)?,
    }
    Ok(())
}

/// Stdout without `print!`'s panic: a report that cannot be written (a full
/// disk, a closed pipe) is an error (exit 1), never a silent success.
pub fn print_out(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|_| out.flush())
        .context("cannot write the report to stdout")
}

/// The results file a command reads: `given`, else the last `check` run's
/// (`<target>/portcheck/last-results.json` of the selected crate). `usage`
/// is the command line that passes a file, for the error.
pub fn results_file(
    given: Option<&std::path::Path>,
    controllers: &Result<Vec<Controller>, metadata::MetadataError>,
    usage: &str,
) -> Result<PathBuf> {
    match (given, controllers) {
        (Some(f), _) => Ok(f.to_path_buf()),
        (None, Ok(c)) if !c.is_empty() => Ok(session::last_results_path(&c[0].target_dir)),
        (None, Err(e)) => bail!("{e}; pass the results file: `{usage}`"),
        (None, Ok(_)) => bail!("no controller crate here; pass the results file: `{usage}`"),
    }
}

/// The planned job as the reports replay it.
pub fn replayable(p: &crate::run::plan::Planned) -> crate::report::replayable::Replayable<'_> {
    crate::report::replayable::Replayable {
        controller: &p.controller,
        vhc: &p.vhc,
        params: &p.params,
        model: &p.model,
        set: &p.set,
        reach: &p.reach,
        code: p.code(),
        work_dir: &p.work_dir,
    }
}
