//! A remote's claim, proven on every command batch it sends. The run holds a secret; the key of
//! claim `k` on agent process `p` is HMAC-SHA256(secret, "swarm claim" | p | k), handed only to
//! the remote the router gave claim `k`. That remote seals each command batch with the claim's
//! number and a 32-byte tag (HMAC under the claim's key of everything before it); the gateway,
//! which holds the secret, derives the key and checks the tag. So a batch is accepted only from
//! whoever holds the newest claim on its process: a stranger's batch is forged, and an older
//! claim's, once a newer claim has spoken, is superseded.

use ring::hmac;

/// The claim number and the tag that follow a sealed batch.
pub const SEAL_BYTES: usize = 4 + TAG_BYTES;
const TAG_BYTES: usize = 32;
const CONTEXT: &[u8] = b"swarm claim";

/// Why a batch was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SealError {
    #[error("{got} bytes are too few for a sealed batch")]
    Unsealed { got: usize },
    #[error("the batch's tag does not match claim {claim}: it is not from the claim's holder")]
    Forged { claim: u32 },
    #[error("the batch is of claim {claim}, superseded by claim {newest}")]
    Superseded { claim: u32, newest: u32 },
}

/// The run's claim secret: 32 random bytes.
#[derive(Clone)]
pub struct ClaimSecret([u8; 32]);

impl ClaimSecret {
    /// A fresh secret from the operating system's random source.
    pub fn generate() -> ClaimSecret {
        use ring::rand::SecureRandom;
        let mut bytes = [0u8; 32];
        ring::rand::SystemRandom::new()
            .fill(&mut bytes)
            .expect("the operating system's random source works");
        ClaimSecret(bytes)
    }

    pub fn to_hex(&self) -> String {
        to_hex(&self.0)
    }

    pub fn from_hex(text: &str) -> Option<ClaimSecret> {
        from_hex(text).map(ClaimSecret)
    }

    /// The key of claim `claim` on agent process `process`.
    pub fn claim_key(&self, process: u32, claim: u32) -> ClaimKey {
        let mut message = [0u8; CONTEXT.len() + 8];
        message[..CONTEXT.len()].copy_from_slice(CONTEXT);
        message[CONTEXT.len()..CONTEXT.len() + 4].copy_from_slice(&process.to_le_bytes());
        message[CONTEXT.len() + 4..].copy_from_slice(&claim.to_le_bytes());
        let tag = hmac::sign(&hmac::Key::new(hmac::HMAC_SHA256, &self.0), &message);
        let mut bytes = [0u8; 32];
        bytes.copy_from_slice(tag.as_ref());
        ClaimKey { claim, bytes }
    }
}

/// The key of one claim, as its holder gets it.
#[derive(Clone, PartialEq, Eq)]
pub struct ClaimKey {
    pub claim: u32,
    bytes: [u8; 32],
}

impl std::fmt::Debug for ClaimKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClaimKey")
            .field("claim", &self.claim)
            .finish_non_exhaustive()
    }
}

impl ClaimKey {
    pub fn to_hex(&self) -> String {
        to_hex(&self.bytes)
    }

    pub fn from_hex(claim: u32, text: &str) -> Option<ClaimKey> {
        from_hex(text).map(|bytes| ClaimKey { claim, bytes })
    }

    fn hmac_key(&self) -> hmac::Key {
        hmac::Key::new(hmac::HMAC_SHA256, &self.bytes)
    }

    /// Appends the claim's number and the tag of everything `out` holds.
    pub fn seal(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.claim.to_le_bytes());
        let tag = hmac::sign(&self.hmac_key(), out);
        out.extend_from_slice(tag.as_ref());
    }
}

/// The gateway's side: checks each batch's seal against the run's secret and remembers the
/// newest claim that has spoken.
pub struct SealCheck {
    secret: ClaimSecret,
    process: u32,
    newest: Option<ClaimKey>,
}

impl SealCheck {
    pub fn new(secret: ClaimSecret, process: u32) -> SealCheck {
        SealCheck {
            secret,
            process,
            newest: None,
        }
    }

    /// The batch without its seal, if the newest claim (or a newer one) sealed it.
    pub fn open<'a>(&mut self, sealed: &'a [u8]) -> Result<&'a [u8], SealError> {
        if sealed.len() < SEAL_BYTES {
            return Err(SealError::Unsealed { got: sealed.len() });
        }
        let (signed, tag) = sealed.split_at(sealed.len() - TAG_BYTES);
        let body = &signed[..signed.len() - 4];
        let claim = u32::from_le_bytes(signed[body.len()..].try_into().expect("4 bytes"));
        let key = match &self.newest {
            Some(k) if k.claim == claim => k.clone(),
            _ => self.secret.claim_key(self.process, claim),
        };
        // ring compares the tags in constant time. A batch is judged by its tag first: only
        // one the claim's holder sealed can be superseded rather than forged.
        if claim == 0 || hmac::verify(&key.hmac_key(), signed, tag).is_err() {
            return Err(SealError::Forged { claim });
        }
        if let Some(newest) = self.newest.as_ref().filter(|k| claim < k.claim) {
            return Err(SealError::Superseded {
                claim,
                newest: newest.claim,
            });
        }
        self.newest = Some(key);
        Ok(body)
    }
}

fn to_hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn from_hex(text: &str) -> Option<[u8; 32]> {
    if text.len() != 64 || !text.is_ascii() {
        return None;
    }
    let mut out = [0u8; 32];
    for (k, byte) in out.iter_mut().enumerate() {
        *byte = u8::from_str_radix(&text[2 * k..2 * k + 2], 16).ok()?;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_newest_claims_holder_gets_a_batch_through() {
        let secret = ClaimSecret::generate();
        let mut check = SealCheck::new(secret.clone(), 3);
        let first = secret.claim_key(3, 1);
        let mut batch = b"commands".to_vec();
        first.seal(&mut batch);
        assert_eq!(check.open(&batch), Ok(&b"commands"[..]));

        let mut forged = b"commands".to_vec();
        ClaimSecret::generate().claim_key(3, 1).seal(&mut forged);
        assert_eq!(check.open(&forged), Err(SealError::Forged { claim: 1 }));
        let mut tampered = batch.clone();
        tampered[0] ^= 1;
        assert_eq!(check.open(&tampered), Err(SealError::Forged { claim: 1 }));
        let mut other_process = b"commands".to_vec();
        secret.claim_key(4, 1).seal(&mut other_process);
        assert_eq!(
            check.open(&other_process),
            Err(SealError::Forged { claim: 1 })
        );

        let mut second = b"newer".to_vec();
        secret.claim_key(3, 2).seal(&mut second);
        assert_eq!(check.open(&second), Ok(&b"newer"[..]));
        assert_eq!(
            check.open(&batch),
            Err(SealError::Superseded {
                claim: 1,
                newest: 2
            })
        );
        assert_eq!(check.open(b"short"), Err(SealError::Unsealed { got: 5 }));
        // Zeros of the right length claim nothing: forged, never superseded.
        assert_eq!(check.open(&[0u8; 200]), Err(SealError::Forged { claim: 0 }));
    }

    #[test]
    fn keys_travel_as_hex() {
        let secret = ClaimSecret::generate();
        let back = ClaimSecret::from_hex(&secret.to_hex()).unwrap();
        assert_eq!(back.claim_key(1, 7), secret.claim_key(1, 7));
        let key = secret.claim_key(1, 7);
        assert_eq!(ClaimKey::from_hex(7, &key.to_hex()), Some(key));
        assert!(ClaimSecret::from_hex("zz").is_none());
    }
}
