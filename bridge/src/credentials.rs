//! The link's keys: a certificate authority made for one run (or one `orchestrator link-keys`
//! call) signs a certificate for each party, and is then forgotten, so no key that could sign
//! another party exists anywhere. A party is named by its certificate's common name, which the
//! run's router matches in its access-control rules:
//! - `router`: the run's Zenoh router (server authentication only);
//! - `gateway-<p>`: the physics host's stand-in for remote agent process `p`;
//! - `remote-<p>`: the remote host that serves agent process `p`.
//!
//! Each party's file holds the authority's certificate, its own certificate and its private
//! key, and is written readable by its owner only.

use rcgen::{
    BasicConstraints, CertificateParams, CertifiedIssuer, DistinguishedName, DnType,
    ExtendedKeyUsagePurpose, IsCa, KeyPair, KeyUsagePurpose,
};
use rustls_pki_types::pem::PemObject;
use rustls_pki_types::CertificateDer;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Why link keys could not be made, read or written.
#[derive(Debug, thiserror::Error)]
pub enum CredentialsError {
    #[error("cannot make the link's certificates")]
    Generate(#[from] rcgen::Error),
    #[error("cannot read link credentials {path}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write link credentials {path}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is no link credentials file: {detail}")]
    Format { path: PathBuf, detail: String },
    #[error("{path} holds the credentials of {found}, where {want} was expected")]
    WrongParty {
        path: PathBuf,
        found: String,
        want: String,
    },
    #[error("the link keys in {dir} have no {party} (they cover agent processes {covered:?}); make keys for this run's remote agents with `orchestrator link-keys`")]
    Missing {
        dir: PathBuf,
        party: String,
        covered: Vec<usize>,
    },
}

/// Who holds a set of credentials.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Party {
    Router,
    Gateway(usize),
    Remote(usize),
}

impl Party {
    /// The certificate's common name, as the router's access control matches it.
    pub fn common_name(self) -> String {
        match self {
            Party::Router => "router".to_string(),
            Party::Gateway(p) => format!("gateway-{p}"),
            Party::Remote(p) => format!("remote-{p}"),
        }
    }
}

impl std::fmt::Display for Party {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.common_name())
    }
}

/// One party's TLS identity: PEM text, as Zenoh's TLS link takes it.
#[derive(Clone, Serialize, Deserialize, PartialEq)]
pub struct Credentials {
    /// The certificate's common name (`router`, `gateway-<p>`, `remote-<p>`).
    pub name: String,
    /// SHA-256 of the authority's certificate: the same on every party of one key set.
    pub ca_fingerprint: String,
    pub ca_certificate: String,
    pub certificate: String,
    pub private_key: String,
}

impl std::fmt::Debug for Credentials {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Credentials")
            .field("name", &self.name)
            .field("ca_fingerprint", &self.ca_fingerprint)
            .finish_non_exhaustive()
    }
}

/// `SHA256:` and the colon-separated hex digest of a certificate's DER bytes.
pub fn fingerprint(der: &[u8]) -> String {
    let digest = ring::digest::digest(&ring::digest::SHA256, der);
    let hex: Vec<String> = digest.as_ref().iter().map(|b| format!("{b:02X}")).collect();
    format!("SHA256:{}", hex.join(":"))
}

/// The fingerprint of the first certificate of a PEM text.
pub fn pem_fingerprint(pem: &str) -> Option<String> {
    CertificateDer::from_pem_slice(pem.as_bytes())
        .ok()
        .map(|der| fingerprint(&der))
}

/// The credentials of every party of a run's link.
#[derive(Clone, Debug)]
pub struct LinkKeys {
    pub ca_fingerprint: String,
    pub router: Credentials,
    pub gateways: BTreeMap<usize, Credentials>,
    pub remotes: BTreeMap<usize, Credentials>,
}

fn leaf_params(party: Party) -> Result<CertificateParams, rcgen::Error> {
    // No names to check: parties are found by the endpoint they are given and proven by the
    // authority's signature, which no other run's certificate carries.
    let mut params = CertificateParams::new(Vec::<String>::new())?;
    params.distinguished_name = DistinguishedName::new();
    params
        .distinguished_name
        .push(DnType::CommonName, party.common_name());
    params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    params.extended_key_usages = vec![match party {
        Party::Router => ExtendedKeyUsagePurpose::ServerAuth,
        _ => ExtendedKeyUsagePurpose::ClientAuth,
    }];
    params.use_authority_key_identifier_extension = true;
    Ok(params)
}

impl LinkKeys {
    /// A fresh authority and the credentials of the router, and of a gateway and a remote for
    /// each agent process in `processes`. The authority's key is dropped on return.
    pub fn generate(processes: &[usize]) -> Result<LinkKeys, CredentialsError> {
        let mut ca = CertificateParams::new(Vec::<String>::new())?;
        ca.distinguished_name = DistinguishedName::new();
        ca.distinguished_name
            .push(DnType::CommonName, "swarm link authority");
        ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
        ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
        let issuer = CertifiedIssuer::self_signed(ca, KeyPair::generate()?)?;
        let ca_pem = issuer.pem();
        let ca_fingerprint = fingerprint(issuer.der());
        let make = |party: Party| -> Result<Credentials, CredentialsError> {
            let key = KeyPair::generate()?;
            let cert = leaf_params(party)?.signed_by(&key, &issuer)?;
            Ok(Credentials {
                name: party.common_name(),
                ca_fingerprint: ca_fingerprint.clone(),
                ca_certificate: ca_pem.clone(),
                certificate: cert.pem(),
                private_key: key.serialize_pem(),
            })
        };
        let mut gateways = BTreeMap::new();
        let mut remotes = BTreeMap::new();
        for &p in processes {
            gateways.insert(p, make(Party::Gateway(p))?);
            remotes.insert(p, make(Party::Remote(p))?);
        }
        Ok(LinkKeys {
            router: make(Party::Router)?,
            ca_fingerprint,
            gateways,
            remotes,
        })
    }

    /// The file a remote host is handed: `remote-<p>.toml` in `dir`.
    pub fn remote_path(dir: &Path, process: usize) -> PathBuf {
        dir.join(format!("remote-{process}.toml"))
    }

    /// The physics host's file: the router's and every gateway's credentials.
    pub fn physics_host_path(dir: &Path) -> PathBuf {
        dir.join("physics-host.toml")
    }

    /// Writes the physics host's file and one file per remote into `dir` (created), each
    /// readable by its owner only; returns the remote files' paths.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>, CredentialsError> {
        std::fs::create_dir_all(dir).map_err(|source| CredentialsError::Write {
            path: dir.to_path_buf(),
            source,
        })?;
        let host = PhysicsHostFile {
            router: self.router.clone(),
            gateway: self
                .gateways
                .iter()
                .map(|(&process, credentials)| ProcessCredentials {
                    process,
                    credentials: credentials.clone(),
                })
                .collect(),
        };
        write_private(&LinkKeys::physics_host_path(dir), &host)?;
        let mut paths = Vec::new();
        for (&process, credentials) in &self.remotes {
            let path = LinkKeys::remote_path(dir, process);
            let file = ProcessCredentials {
                process,
                credentials: credentials.clone(),
            };
            write_private(&path, &file)?;
            paths.push(path);
        }
        Ok(paths)
    }

    /// Reads the key set `write` left in `dir`, checking that it covers `processes`.
    pub fn read(dir: &Path, processes: &[usize]) -> Result<LinkKeys, CredentialsError> {
        let path = LinkKeys::physics_host_path(dir);
        let host: PhysicsHostFile = read_toml(&path)?;
        expect_party(&path, &host.router, Party::Router)?;
        let mut gateways = BTreeMap::new();
        for g in host.gateway {
            expect_party(&path, &g.credentials, Party::Gateway(g.process))?;
            gateways.insert(g.process, g.credentials);
        }
        let mut remotes = BTreeMap::new();
        for &p in processes {
            if !gateways.contains_key(&p) {
                return Err(CredentialsError::Missing {
                    dir: dir.to_path_buf(),
                    party: Party::Gateway(p).common_name(),
                    covered: gateways.keys().copied().collect(),
                });
            }
            let remote_path = LinkKeys::remote_path(dir, p);
            if remote_path.exists() {
                remotes.insert(p, read_process_file(&remote_path, Party::Remote(p))?);
            }
        }
        Ok(LinkKeys {
            ca_fingerprint: host.router.ca_fingerprint.clone(),
            router: host.router,
            gateways,
            remotes,
        })
    }
}

/// What one party's file holds besides its credentials: the agent process it is for.
#[derive(Serialize, Deserialize)]
struct ProcessCredentials {
    process: usize,
    #[serde(flatten)]
    credentials: Credentials,
}

#[derive(Serialize, Deserialize)]
struct PhysicsHostFile {
    router: Credentials,
    gateway: Vec<ProcessCredentials>,
}

/// What a gateway process is handed by its run (`gateway-<p>.toml` in the run's private
/// folder): the run's claim secret (hex) and, on a TLS link, its credentials.
#[derive(Serialize, Deserialize)]
pub struct GatewaySecrets {
    pub process: usize,
    pub claim_secret: String,
    pub credentials: Option<Credentials>,
}

impl GatewaySecrets {
    pub fn path(dir: &Path, process: usize) -> PathBuf {
        dir.join(format!("gateway-{process}.toml"))
    }

    pub fn write(&self, path: &Path) -> Result<(), CredentialsError> {
        write_private(path, self)
    }

    pub fn read(path: &Path) -> Result<GatewaySecrets, CredentialsError> {
        let file: GatewaySecrets = read_toml(path)?;
        if let Some(c) = &file.credentials {
            expect_party(path, c, Party::Gateway(file.process))?;
        }
        Ok(file)
    }
}

/// Reads a remote's file (`remote-<p>.toml`): its agent process and credentials.
pub fn read_remote_file(path: &Path) -> Result<(usize, Credentials), CredentialsError> {
    let file: ProcessCredentials = read_toml(path)?;
    expect_party(path, &file.credentials, Party::Remote(file.process))?;
    Ok((file.process, file.credentials))
}

fn read_process_file(path: &Path, want: Party) -> Result<Credentials, CredentialsError> {
    let file: ProcessCredentials = read_toml(path)?;
    expect_party(path, &file.credentials, want)?;
    Ok(file.credentials)
}

fn expect_party(path: &Path, c: &Credentials, want: Party) -> Result<(), CredentialsError> {
    if c.name != want.common_name() {
        return Err(CredentialsError::WrongParty {
            path: path.to_path_buf(),
            found: c.name.clone(),
            want: want.common_name(),
        });
    }
    match pem_fingerprint(&c.ca_certificate) {
        Some(f) if f == c.ca_fingerprint => Ok(()),
        Some(f) => Err(CredentialsError::Format {
            path: path.to_path_buf(),
            detail: format!(
                "ca_fingerprint {} is not that of its ca_certificate ({f})",
                c.ca_fingerprint
            ),
        }),
        None => Err(CredentialsError::Format {
            path: path.to_path_buf(),
            detail: "ca_certificate holds no PEM certificate".to_string(),
        }),
    }
}

fn read_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, CredentialsError> {
    let text = std::fs::read_to_string(path).map_err(|source| CredentialsError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    toml::from_str(&text).map_err(|e| CredentialsError::Format {
        path: path.to_path_buf(),
        detail: e.message().to_string(),
    })
}

/// Writes `value` as TOML to `path`, created readable and writable by its owner only.
pub fn write_private<T: Serialize>(path: &Path, value: &T) -> Result<(), CredentialsError> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let text = toml::to_string(value).map_err(|e| CredentialsError::Format {
        path: path.to_path_buf(),
        detail: e.to_string(),
    })?;
    let err = |source| CredentialsError::Write {
        path: path.to_path_buf(),
        source,
    };
    // Never widen the mode of a file that exists: remove it and create it anew.
    let _ = std::fs::remove_file(path);
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)
        .map_err(err)?;
    file.write_all(b"# Link credentials: private, keep them off shared folders.\n")
        .and_then(|()| file.write_all(text.as_bytes()))
        .map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_set_round_trips_through_its_files_and_names_every_party() {
        let keys = LinkKeys::generate(&[3, 6]).unwrap();
        assert_eq!(keys.router.name, "router");
        assert_eq!(keys.gateways[&6].name, "gateway-6");
        assert_eq!(keys.remotes[&3].name, "remote-3");
        assert!(keys.ca_fingerprint.starts_with("SHA256:"));
        let dir = std::env::temp_dir().join(format!("link-keys-{}", std::process::id()));
        let written = keys.write(&dir).unwrap();
        assert_eq!(written.len(), 2);
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&written[0]).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600, "only its owner reads a key file");
        let back = LinkKeys::read(&dir, &[3, 6]).unwrap();
        assert_eq!(back.router, keys.router);
        assert_eq!(back.remotes[&3], keys.remotes[&3]);
        let (p, remote) = read_remote_file(&written[1]).unwrap();
        assert_eq!((p, remote.name.as_str()), (6, "remote-6"));
        let missing = LinkKeys::read(&dir, &[3, 4]).unwrap_err().to_string();
        assert!(
            missing.contains("gateway-4") && missing.contains("[3, 6]"),
            "{missing}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn two_key_sets_share_no_authority() {
        let a = LinkKeys::generate(&[0]).unwrap();
        let b = LinkKeys::generate(&[0]).unwrap();
        assert_ne!(a.ca_fingerprint, b.ca_fingerprint);
        assert_eq!(
            pem_fingerprint(&a.remotes[&0].ca_certificate).as_deref(),
            Some(a.ca_fingerprint.as_str())
        );
    }
}
