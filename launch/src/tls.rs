//! `railopt tls-init`: a new certificate authority and the certificates a
//! study and its hosts present to each other over mutual TLS.
//!
//! The CA signs two leaf certificates, the study's (server and client
//! authentication; it names the addresses hosts connect to, since each host
//! checks that name) and the hosts' (client authentication; every host of
//! the study presents the same one). The CA's key is dropped once both are
//! signed: nobody, not even whoever ran `tls-init`, can sign a further
//! certificate that the study would take. New hosts get copies of
//! `ca.pem`, `host.pem` and `host.key`; to shut out every holder of the old
//! files, run `tls-init` again into a new directory and restart the study.

use std::io::Write as _;
use std::os::unix::fs::{DirBuilderExt as _, OpenOptionsExt as _};
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use railopt_messages::cluster::tls_files;
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};

/// Years a certificate stays valid from the start of this year.
pub const VALID_YEARS: i32 = 5;

/// What `tls-init` wrote.
#[derive(Debug, Clone)]
pub struct TlsDir {
    /// The directory.
    pub dir: PathBuf,
    /// The names the study's certificate holds.
    pub study_names: Vec<String>,
}

/// The names a study's certificate holds by default: this machine's host
/// name (where it can be read), `localhost` and `127.0.0.1`.
pub fn default_study_names() -> Vec<String> {
    let mut names = Vec::new();
    if let Ok(name) = std::fs::read_to_string("/proc/sys/kernel/hostname") {
        let name = name.trim();
        if !name.is_empty() && name != "localhost" {
            names.push(name.to_owned());
        }
    }
    names.extend(["localhost".to_owned(), "127.0.0.1".to_owned()]);
    names
}

/// The calendar year now (UTC), for the certificates' validity.
fn this_year() -> i32 {
    let days = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() / 86_400);
    civil_year(days as i64)
}

/// The civil year of a day counted from 1970-01-01 (Howard Hinnant's
/// days-to-civil algorithm).
fn civil_year(days: i64) -> i32 {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    (yoe + era * 400 + i64::from(month <= 2)) as i32
}

fn leaf(
    names: Vec<String>,
    common_name: &str,
    usages: Vec<ExtendedKeyUsagePurpose>,
) -> anyhow::Result<CertificateParams> {
    let mut params = CertificateParams::new(names)
        .with_context(|| format!("the names of the {common_name} certificate"))?;
    params
        .distinguished_name
        .push(DnType::CommonName, common_name);
    params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    params.extended_key_usages = usages;
    params.use_authority_key_identifier_extension = true;
    Ok(params)
}

/// Writes a new CA and the study's and hosts' certificates and keys into
/// `dir` (created `0700` if missing). Refuses to overwrite any of them:
/// hosts holding the old files would be shut out without a word.
pub fn write_tls_dir(dir: &Path, study_names: &[String]) -> anyhow::Result<TlsDir> {
    if study_names.is_empty() {
        bail!("the study's certificate needs at least one name (--study-host)");
    }
    for name in [
        tls_files::CA,
        tls_files::STUDY_CERT,
        tls_files::STUDY_KEY,
        tls_files::HOST_CERT,
        tls_files::HOST_KEY,
    ] {
        let path = dir.join(name);
        if path.exists() {
            bail!(
                "`{}` exists already; tls-init writes a new CA only into a directory without one \
                 (hosts holding the old files would be shut out)",
                path.display()
            );
        }
    }
    match std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
    {
        Ok(()) => {}
        Err(e) => return Err(e).with_context(|| format!("creating `{}`", dir.display())),
    }

    let year = this_year();
    let validity = |params: &mut CertificateParams| {
        params.not_before = rcgen::date_time_ymd(year, 1, 1);
        params.not_after = rcgen::date_time_ymd(year + VALID_YEARS, 1, 1);
    };
    let mut ca = CertificateParams::new(Vec::<String>::new()).context("the CA's parameters")?;
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.distinguished_name
        .push(DnType::CommonName, "railopt study CA");
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    validity(&mut ca);
    let ca_key = KeyPair::generate().context("generating the CA's key")?;
    let ca_cert = ca
        .self_signed(&ca_key)
        .context("signing the CA's certificate")?;
    let issuer = Issuer::new(ca, ca_key);

    let mut study = leaf(
        study_names.to_vec(),
        "railopt study",
        vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ],
    )?;
    validity(&mut study);
    let study_key = KeyPair::generate().context("generating the study's key")?;
    let study_cert = study
        .signed_by(&study_key, &issuer)
        .context("signing the study's certificate")?;

    let mut host = leaf(
        vec!["railopt-host".to_owned()],
        "railopt host",
        vec![ExtendedKeyUsagePurpose::ClientAuth],
    )?;
    validity(&mut host);
    let host_key = KeyPair::generate().context("generating the hosts' key")?;
    let host_cert = host
        .signed_by(&host_key, &issuer)
        .context("signing the hosts' certificate")?;
    // The CA's key ends here.
    drop(issuer);

    write_new(&dir.join(tls_files::CA), &ca_cert.pem(), 0o644)?;
    write_new(&dir.join(tls_files::STUDY_CERT), &study_cert.pem(), 0o644)?;
    write_new(
        &dir.join(tls_files::STUDY_KEY),
        &study_key.serialize_pem(),
        0o600,
    )?;
    write_new(&dir.join(tls_files::HOST_CERT), &host_cert.pem(), 0o644)?;
    write_new(
        &dir.join(tls_files::HOST_KEY),
        &host_key.serialize_pem(),
        0o600,
    )?;
    Ok(TlsDir {
        dir: dir.to_owned(),
        study_names: study_names.to_vec(),
    })
}

/// Creates `path` with `mode` from the start (a key is never readable by
/// others, not even for a moment) and writes `text`.
fn write_new(path: &Path, text: &str, mode: u32) -> anyhow::Result<()> {
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(mode)
        .open(path)
        .with_context(|| format!("creating `{}`", path.display()))?;
    file.write_all(text.as_bytes())
        .and_then(|()| file.sync_all())
        .with_context(|| format!("writing `{}`", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_years_of_known_days() {
        let year = this_year();
        assert!((2025..2200).contains(&year), "{year}");
        // Known days.
        let year_of = civil_year;
        assert_eq!(year_of(0), 1970);
        assert_eq!(year_of(364), 1970);
        assert_eq!(year_of(365), 1971);
        // 2000-02-29 is day 11016, 2000-12-31 day 11322, 2001-01-01 day 11323.
        assert_eq!(year_of(11_016), 2000);
        assert_eq!(year_of(11_322), 2000);
        assert_eq!(year_of(11_323), 2001);
    }
}
