//! `railopt tls-init DIR`: the CA, certificates and keys for a study that
//! listens on `tls/ADDRESS:PORT` and the hosts that join it.

use std::path::PathBuf;

use railopt_messages::cluster::tls_files;

use crate::tls::{default_study_names, write_tls_dir};

/// Arguments of `railopt tls-init`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Directory to write (created `0700`; must not hold a CA yet).
    pub dir: PathBuf,
    /// Names and addresses hosts use to reach the study, comma-separated;
    /// the study's certificate holds exactly these (default: this
    /// machine's host name, `localhost` and `127.0.0.1`).
    #[arg(long, value_name = "NAME,…", value_delimiter = ',')]
    pub study_host: Vec<String>,
}

/// Runs `railopt tls-init`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let names = if args.study_host.is_empty() {
        default_study_names()
    } else {
        args.study_host
    };
    let written = write_tls_dir(&args.dir, &names)?;
    let dir = written.dir.display();
    railopt_messages::log_line!(
        "railopt: wrote a new CA and certificates to `{dir}` (the study's names {}). \
         The study runs with --listen tls/ADDRESS:PORT --tls-dir {dir}; each host needs copies \
         of {}, {} and {} in a directory of its own (--tls-dir), and {} stays on the study's machine",
        written.study_names.join(", "),
        tls_files::CA,
        tls_files::HOST_CERT,
        tls_files::HOST_KEY,
        tls_files::STUDY_KEY,
    );
    Ok(())
}
