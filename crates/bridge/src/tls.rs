//! The run's certificates: one certificate authority per deployment, one certificate and
//! key per host, for Zenoh's QUIC transport (TLS 1.3) with mutual authentication.
//!
//! A bridge with `--tls DIR` reads `DIR/ca.pem` (the authority it trusts), `DIR/<host>.pem`
//! and `DIR/<host>.key` (its own identity). Both ends present a certificate and check the
//! other's against the authority, so a host without a certificate of the run's authority
//! cannot even open a session. [`generate`] (`swarm bridge certs`) makes the files; only
//! `ca.pem` and a host's own pair are copied to that host, `ca.key` stays with whoever
//! hands out certificates.

use std::fs;
use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa,
    Issuer, KeyPair, KeyUsagePurpose,
};

use crate::BridgeError;

/// The files of one host's TLS identity.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    /// The run's certificate authority (PEM).
    pub ca: PathBuf,
    /// This host's certificate (PEM), signed by the authority.
    pub certificate: PathBuf,
    /// This host's private key (PEM).
    pub key: PathBuf,
}

impl TlsFiles {
    /// `DIR/ca.pem`, `DIR/<host>.pem`, `DIR/<host>.key`, each checked to be readable.
    pub fn in_dir(dir: &Path, host: &str) -> Result<Self, BridgeError> {
        let files = Self {
            ca: dir.join("ca.pem"),
            certificate: dir.join(format!("{host}.pem")),
            key: dir.join(format!("{host}.key")),
        };
        for path in [&files.ca, &files.certificate, &files.key] {
            fs::File::open(path).map_err(|e| {
                BridgeError::Input(format!(
                    "--tls {}: {}: {e} (make the files with `swarm bridge certs --out {} {host}`)",
                    dir.display(),
                    path.display(),
                    dir.display(),
                ))
            })?;
        }
        Ok(files)
    }
}

/// One host to make a certificate for: its name (the certificate's common name, the
/// bridge's `--host`) and the names and addresses the others reach it by.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HostSpec {
    pub host: String,
    pub addresses: Vec<String>,
}

impl HostSpec {
    /// `HOST` or `HOST=ADDR,ADDR…` (e.g. `a=10.0.0.1,a.lab`).
    pub fn parse(text: &str) -> Result<Self, String> {
        let (host, addresses) = match text.split_once('=') {
            Some((host, rest)) => (
                host,
                rest.split(',')
                    .map(str::trim)
                    .filter(|s| !s.is_empty())
                    .map(str::to_owned)
                    .collect(),
            ),
            None => (text, Vec::new()),
        };
        crate::check_host_name(host).map_err(|e| format!("{text:?}: {e}"))?;
        Ok(Self {
            host: host.to_owned(),
            addresses,
        })
    }
}

/// What [`generate`] wrote.
#[derive(Debug)]
pub struct Generated {
    /// Whether the authority was made now (else an existing one signed).
    pub new_authority: bool,
    pub files: Vec<PathBuf>,
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> BridgeError + '_ {
    move |e| BridgeError::Input(format!("{}: {e}", path.display()))
}

fn cert_error(what: &str) -> impl FnOnce(rcgen::Error) -> BridgeError + '_ {
    move |e| BridgeError::Input(format!("{what}: {e}"))
}

/// Writes `contents` to a new file (refused if it exists, unless `replace`) with `mode`.
fn write_new(path: &Path, contents: &str, mode: u32, replace: bool) -> Result<(), BridgeError> {
    if path.exists() && !replace {
        return Err(BridgeError::Input(format!(
            "{} exists (--force replaces it)",
            path.display()
        )));
    }
    let mut file = fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(mode)
        .open(path)
        .map_err(io_error(path))?;
    file.write_all(contents.as_bytes())
        .and_then(|()| file.sync_all())
        .map_err(io_error(path))
}

/// Makes `out/ca.pem` and `out/ca.key` unless they exist (then they sign), and a
/// certificate and key per host. Every host's certificate serves both ends of a link (it
/// listens and connects), names the host as its common name and carries the addresses as
/// subject alternative names, with the host name and the loopback addresses (a run on
/// one machine, the tests).
pub fn generate(out: &Path, hosts: &[HostSpec], replace: bool) -> Result<Generated, BridgeError> {
    if hosts.is_empty() {
        return Err(BridgeError::Input(
            "no hosts: name every host of the run (e.g. `a=10.0.0.1 b=10.0.0.2`)".to_owned(),
        ));
    }
    fs::create_dir_all(out).map_err(io_error(out))?;
    let (ca_pem, ca_key) = (out.join("ca.pem"), out.join("ca.key"));
    let mut files = Vec::new();
    let new_authority = !ca_pem.exists();
    let (ca_cert_pem, ca_key_pair) = if new_authority {
        let key = KeyPair::generate().map_err(cert_error("a key for the authority"))?;
        let mut params =
            CertificateParams::new(Vec::<String>::new()).map_err(cert_error("the authority"))?;
        let mut name = DistinguishedName::new();
        name.push(DnType::CommonName, "rigidswarm run authority");
        params.distinguished_name = name;
        params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
        params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
        let cert = params
            .self_signed(&key)
            .map_err(cert_error("the authority"))?;
        write_new(&ca_key, &key.serialize_pem(), 0o600, replace)?;
        write_new(&ca_pem, &cert.pem(), 0o644, replace)?;
        files.extend([ca_pem.clone(), ca_key.clone()]);
        (cert.pem(), key)
    } else {
        let key_pem = fs::read_to_string(&ca_key).map_err(|e| {
            BridgeError::Input(format!(
                "{} exists but {}: {e} (the authority's key signs new hosts)",
                ca_pem.display(),
                ca_key.display()
            ))
        })?;
        let key = KeyPair::from_pem(&key_pem).map_err(cert_error("ca.key"))?;
        let cert = fs::read_to_string(&ca_pem).map_err(io_error(&ca_pem))?;
        (cert, key)
    };
    let issuer =
        Issuer::from_ca_cert_pem(&ca_cert_pem, ca_key_pair).map_err(cert_error("ca.pem"))?;
    for spec in hosts {
        let mut names = vec![
            spec.host.clone(),
            "localhost".to_owned(),
            "127.0.0.1".to_owned(),
            "::1".to_owned(),
        ];
        for address in &spec.addresses {
            if !names.contains(address) {
                names.push(address.clone());
            }
        }
        let mut params = CertificateParams::new(names)
            .map_err(|e| BridgeError::Input(format!("host {}: {e}", spec.host)))?;
        let mut name = DistinguishedName::new();
        name.push(DnType::CommonName, spec.host.as_str());
        params.distinguished_name = name;
        params.is_ca = IsCa::ExplicitNoCa;
        params.key_usages = vec![
            KeyUsagePurpose::DigitalSignature,
            KeyUsagePurpose::KeyEncipherment,
        ];
        params.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        let key = KeyPair::generate().map_err(cert_error("a host key"))?;
        let cert = params
            .signed_by(&key, &issuer)
            .map_err(|e| BridgeError::Input(format!("host {}: {e}", spec.host)))?;
        let (cert_path, key_path) = (
            out.join(format!("{}.pem", spec.host)),
            out.join(format!("{}.key", spec.host)),
        );
        write_new(&key_path, &key.serialize_pem(), 0o600, replace)?;
        write_new(&cert_path, &cert.pem(), 0o644, replace)?;
        files.extend([cert_path, key_path]);
    }
    Ok(Generated {
        new_authority,
        files,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn host_specs_parse() {
        assert_eq!(
            HostSpec::parse("a=10.0.0.1, a.lab").unwrap(),
            HostSpec {
                host: "a".to_owned(),
                addresses: vec!["10.0.0.1".to_owned(), "a.lab".to_owned()]
            }
        );
        assert_eq!(
            HostSpec::parse("b").unwrap().addresses,
            Vec::<String>::new()
        );
        assert!(HostSpec::parse("a b=1").is_err());
        assert!(HostSpec::parse("=1").is_err());
    }

    #[test]
    fn keys_are_private_and_a_second_call_signs_with_the_same_authority() {
        let dir = std::env::temp_dir().join(format!("rigidswarm-certs-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        let first = generate(&dir, &[HostSpec::parse("a").unwrap()], false).unwrap();
        assert!(first.new_authority);
        use std::os::unix::fs::PermissionsExt;
        for key in ["ca.key", "a.key"] {
            let mode = fs::metadata(dir.join(key)).unwrap().permissions().mode();
            assert_eq!(mode & 0o077, 0, "{key} readable by others: {mode:o}");
        }
        let ca = fs::read_to_string(dir.join("ca.pem")).unwrap();
        let second = generate(&dir, &[HostSpec::parse("b").unwrap()], false).unwrap();
        assert!(!second.new_authority);
        assert_eq!(fs::read_to_string(dir.join("ca.pem")).unwrap(), ca);
        // A host's files are not replaced without being asked.
        let again = generate(&dir, &[HostSpec::parse("a").unwrap()], false).unwrap_err();
        assert!(again.to_string().contains("a.key exists"), "{again}");
        fs::remove_dir_all(&dir).unwrap();
    }
}
