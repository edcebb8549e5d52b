//! `l2e certs`: a private CA and one server certificate signed by it (`ca.crt`, `tls.crt`, `tls.key`) for the deployments' TLS.
//!
//! The server certificate's subject alternative names are the given hosts
//! plus `localhost` and `127.0.0.1` (the health probes and metrics endpoints
//! reach their own service on loopback). Every service presents the same
//! certificate and trusts `ca.crt`. The CA's private key is not written: the
//! CA signs this one certificate and nothing else; to add a host, issue a new
//! set with `--force` and roll it out everywhere.

use anyhow::{Context, Result, bail};
use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa,
    Issuer, KeyPair, KeyUsagePurpose, SanType,
};
use std::net::IpAddr;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// The files written, in `--out`.
pub const FILES: [&str; 3] = ["ca.crt", "tls.crt", "tls.key"];

/// Names every certificate holds besides `--hosts`.
const LOOPBACK: [&str; 2] = ["localhost", "127.0.0.1"];

/// Flags of `l2e certs`.
#[derive(clap::Args, Debug)]
pub struct CertsArgs {
    /// Directory to write ca.crt, tls.crt and tls.key to (made when missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Comma-separated DNS names or IP addresses the services are reached by
    /// (localhost and 127.0.0.1 are always added).
    #[arg(long, value_name = "H1,H2,...", value_delimiter = ',', required = true)]
    pub hosts: Vec<String>,
    /// Days the CA and the certificate are valid, from now.
    #[arg(long, default_value_t = 365)]
    pub days: u32,
    /// Replace existing files in --out.
    #[arg(long)]
    pub force: bool,
}

/// What was written (printed as JSON).
#[derive(serde::Serialize, Debug)]
pub struct CertsReport {
    /// The files, in the order of [`FILES`].
    pub files: Vec<PathBuf>,
    /// Subject alternative names of tls.crt.
    pub names: Vec<String>,
    /// Validity in days.
    pub days: u32,
}

/// Malformed flags: the message names the flag (exit code 2).
#[derive(Debug, thiserror::Error)]
#[error("{flag}: {message}")]
pub struct InputError {
    /// The flag at fault.
    pub flag: &'static str,
    /// What is wrong with it.
    pub message: String,
}

fn input(flag: &'static str, message: impl Into<String>) -> anyhow::Error {
    InputError {
        flag,
        message: message.into(),
    }
    .into()
}

/// The certificate's names: `hosts` (trimmed, checked) then localhost and
/// 127.0.0.1, without repeats.
pub fn names(hosts: &[String]) -> Result<Vec<String>> {
    let mut names: Vec<String> = Vec::new();
    for h in hosts {
        let h = h.trim();
        if h.is_empty() {
            return Err(input("--hosts", "an empty host name in the list"));
        }
        if h.parse::<IpAddr>().is_err() && !valid_dns_name(h) {
            return Err(input(
                "--hosts",
                format!(
                    "{h:?} is neither an IP address nor a DNS name (letters, digits, '-', \
                     dot-separated labels, an optional leading '*.')"
                ),
            ));
        }
        if let Some(rest) = h.strip_prefix("*.")
            && !rest.contains('.')
        {
            return Err(input(
                "--hosts",
                format!(
                    "{h:?}: a wildcard needs at least two labels after '*.' (TLS clients, \
                     rustls and NSS among them, never match {h:?}; write *.{rest}.NAMESPACE or \
                     name each host)"
                ),
            ));
        }
        let h = h.to_ascii_lowercase();
        if !names.contains(&h) {
            names.push(h);
        }
    }
    for l in LOOPBACK {
        if !names.iter().any(|n| n == l) {
            names.push(l.to_owned());
        }
    }
    Ok(names)
}

/// A DNS name a certificate may hold: labels of letters, digits and '-'
/// (not at either end), at most 63 bytes each, 253 in all; `*.` may lead.
fn valid_dns_name(name: &str) -> bool {
    let rest = name.strip_prefix("*.").unwrap_or(name);
    !rest.is_empty()
        && name.len() <= 253
        && rest.split('.').all(|label| {
            !label.is_empty()
                && label.len() <= 63
                && label
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b == b'-')
                && !label.starts_with('-')
                && !label.ends_with('-')
        })
}

/// PEM texts of a new CA certificate, a server certificate signed by it for
/// `names`, and the server's private key, valid from now for `days` days.
pub struct Generated {
    /// `ca.crt`.
    pub ca_cert: String,
    /// `tls.crt`.
    pub cert: String,
    /// `tls.key`.
    pub key: String,
}

/// Makes the CA and the server certificate (ECDSA P-256, SHA-256).
pub fn generate(names: &[String], days: u32) -> Result<Generated> {
    let now = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .context("the clock is before 1970")?
        .as_secs();
    // an hour of slack for clocks a little behind
    let not_before =
        time::OffsetDateTime::from_unix_timestamp(now as i64 - 3600).context("the current time")?;
    let not_after =
        time::OffsetDateTime::from_unix_timestamp(now as i64 + i64::from(days) * 86_400)
            .map_err(|e| input("--days", format!("{days} days from now: {e}")))?;

    let ca_key = KeyPair::generate().context("generating the CA key")?;
    let mut ca = CertificateParams::default();
    ca.distinguished_name = DistinguishedName::new();
    ca.distinguished_name.push(DnType::CommonName, "l2e CA");
    ca.distinguished_name.push(DnType::OrganizationName, "l2e");
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    ca.not_before = not_before;
    ca.not_after = not_after;
    let ca_cert = ca.self_signed(&ca_key).context("signing the CA")?;
    let issuer = Issuer::new(ca, ca_key);

    let key = KeyPair::generate().context("generating the server key")?;
    let mut leaf = CertificateParams::default();
    leaf.subject_alt_names = names
        .iter()
        .map(|n| {
            Ok(match n.parse::<IpAddr>() {
                Ok(ip) => SanType::IpAddress(ip),
                Err(_) => SanType::DnsName(
                    n.clone()
                        .try_into()
                        .map_err(|e| input("--hosts", format!("{n:?}: {e}")))?,
                ),
            })
        })
        .collect::<Result<_>>()?;
    leaf.distinguished_name = DistinguishedName::new();
    leaf.distinguished_name.push(
        DnType::CommonName,
        names.first().map_or("l2e", String::as_str),
    );
    leaf.distinguished_name
        .push(DnType::OrganizationName, "l2e");
    leaf.is_ca = IsCa::ExplicitNoCa;
    leaf.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    leaf.extended_key_usages = vec![
        ExtendedKeyUsagePurpose::ServerAuth,
        ExtendedKeyUsagePurpose::ClientAuth,
    ];
    leaf.use_authority_key_identifier_extension = true;
    leaf.not_before = not_before;
    leaf.not_after = not_after;
    let cert = leaf
        .signed_by(&key, &issuer)
        .context("signing the server certificate")?;
    Ok(Generated {
        ca_cert: ca_cert.pem(),
        cert: cert.pem(),
        key: key.serialize_pem(),
    })
}

/// `l2e certs`: checks the flags, refuses to replace files without
/// `--force`, and writes the three files (tls.key readable by its owner only).
pub fn run(args: &CertsArgs) -> Result<CertsReport> {
    if args.days == 0 {
        bail!(input("--days", "must be at least 1"));
    }
    if args.days > 100 * 365 {
        bail!(input("--days", format!("{} is over 100 years", args.days)));
    }
    let names = names(&args.hosts)?;
    let out = &args.out;
    if out.exists() && !out.is_dir() {
        bail!(input(
            "--out",
            format!("{} exists and is not a directory", out.display())
        ));
    }
    let paths: Vec<PathBuf> = FILES.iter().map(|f| out.join(f)).collect();
    if !args.force {
        let existing: Vec<String> = paths
            .iter()
            .filter(|p| p.exists())
            .map(|p| p.display().to_string())
            .collect();
        if !existing.is_empty() {
            bail!(input(
                "--out",
                format!(
                    "{} already exist(s); pass --force to replace them",
                    existing.join(", ")
                )
            ));
        }
    }
    let generated = generate(&names, args.days)?;
    std::fs::create_dir_all(out).with_context(|| format!("--out: creating {}", out.display()))?;
    write(&paths[0], &generated.ca_cert, 0o644)?;
    write(&paths[1], &generated.cert, 0o644)?;
    write(&paths[2], &generated.key, 0o600)?;
    Ok(CertsReport {
        files: paths,
        names,
        days: args.days,
    })
}

/// Writes `text` to `path` through a temporary file beside it, with `mode`.
fn write(path: &Path, text: &str, mode: u32) -> Result<()> {
    use std::io::Write as _;
    let tmp = path.with_extension("tmp");
    let mut opts = std::fs::OpenOptions::new();
    opts.write(true).create(true).truncate(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt as _;
        opts.mode(mode);
    }
    #[cfg(not(unix))]
    let _ = mode;
    let mut f = opts
        .open(&tmp)
        .with_context(|| format!("writing {}", tmp.display()))?;
    f.write_all(text.as_bytes())
        .and_then(|()| f.sync_all())
        .with_context(|| format!("writing {}", tmp.display()))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        std::fs::set_permissions(&tmp, std::fs::Permissions::from_mode(mode))
            .with_context(|| format!("setting the mode of {}", tmp.display()))?;
    }
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_add_loopback_once_and_refuse_garbage() {
        let n = names(&[
            "planner".into(),
            "replay-0.replay".into(),
            "localhost".into(),
        ])
        .unwrap();
        assert_eq!(n, ["planner", "replay-0.replay", "localhost", "127.0.0.1"]);
        let n = names(&["10.0.0.7".into(), "*.replay.l2e.svc".into()]).unwrap();
        assert_eq!(
            n,
            ["10.0.0.7", "*.replay.l2e.svc", "localhost", "127.0.0.1"]
        );
        for bad in ["", "a b", "-x", "x..y", "under_score", "ümlaut", "*.replay"] {
            let e = names(&[bad.to_owned()]).unwrap_err();
            assert!(e.to_string().starts_with("--hosts: "), "{bad:?}: {e}");
        }
    }

    #[test]
    fn certificates_are_pem_and_the_key_is_not_in_the_certificates() {
        let g = generate(&names(&["planner".into()]).unwrap(), 2).unwrap();
        assert!(g.ca_cert.starts_with("-----BEGIN CERTIFICATE-----"));
        assert!(g.cert.starts_with("-----BEGIN CERTIFICATE-----"));
        assert!(g.key.starts_with("-----BEGIN PRIVATE KEY-----"));
        assert_ne!(g.ca_cert, g.cert);
        assert!(!g.cert.contains("PRIVATE"));
    }

    #[test]
    fn refuses_to_overwrite_without_force() {
        let dir = tempfile::tempdir().unwrap();
        let args = |force| CertsArgs {
            out: dir.path().join("tls"),
            hosts: vec!["planner".into()],
            days: 1,
            force,
        };
        run(&args(false)).unwrap();
        let first = std::fs::read_to_string(dir.path().join("tls/tls.crt")).unwrap();
        let e = run(&args(false)).unwrap_err();
        assert!(
            e.downcast_ref::<InputError>()
                .is_some_and(|i| i.flag == "--out")
        );
        assert!(e.to_string().contains("--force"), "{e}");
        assert_eq!(
            std::fs::read_to_string(dir.path().join("tls/tls.crt")).unwrap(),
            first
        );
        run(&args(true)).unwrap();
        assert_ne!(
            std::fs::read_to_string(dir.path().join("tls/tls.crt")).unwrap(),
            first
        );
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            let mode = std::fs::metadata(dir.path().join("tls/tls.key"))
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o777, 0o600);
        }
    }

    #[test]
    fn bad_days_name_the_flag() {
        let dir = tempfile::tempdir().unwrap();
        let e = run(&CertsArgs {
            out: dir.path().into(),
            hosts: vec!["h".into()],
            days: 0,
            force: false,
        })
        .unwrap_err();
        assert!(e.to_string().starts_with("--days: "), "{e}");
    }
}
