//! Robot ownership on the wire: a session's secret and the HMAC-SHA256 tags that prove it.
//!
//! A task sent as a Zenoh *query* on `{prefix}/{robot}/task` creates an **owned** session; the
//! reply — which Zenoh routes to the querier alone — carries the session's secret (64 hex
//! digits from the operating system's random source). From then on every message for that robot
//! carries in its Zenoh attachment the tag `hex(HMAC-SHA256(key = the secret's 64 ASCII
//! characters, message = the payload bytes))`: states and task replacements from the client
//! (checked in constant time; anything else is refused and leaves the session untouched), and
//! commands and errors from the service (the client drops a message whose tag is wrong: a
//! forged command is never applied).

use hmac::{Hmac, Mac};
use sha2::Sha256;

type HmacSha256 = Hmac<Sha256>;

/// Hex digits of a secret and of a tag.
pub const HEX_LEN: usize = 64;

/// A session secret: 32 random bytes as 64 lowercase hex digits.
#[derive(Clone, PartialEq, Eq)]
pub struct Secret([u8; HEX_LEN]);

impl std::fmt::Debug for Secret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Secret(…)")
    }
}

fn hex_into(bytes: &[u8], out: &mut [u8]) {
    const DIGITS: &[u8; 16] = b"0123456789abcdef";
    for (i, b) in bytes.iter().enumerate() {
        out[2 * i] = DIGITS[(b >> 4) as usize];
        out[2 * i + 1] = DIGITS[(b & 15) as usize];
    }
}

fn unhex(text: &[u8], out: &mut [u8]) -> bool {
    if text.len() != 2 * out.len() {
        return false;
    }
    let digit = |c: u8| match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        b'A'..=b'F' => Some(c - b'A' + 10),
        _ => None,
    };
    for (i, o) in out.iter_mut().enumerate() {
        match (digit(text[2 * i]), digit(text[2 * i + 1])) {
            (Some(h), Some(l)) => *o = (h << 4) | l,
            _ => return false,
        }
    }
    true
}

impl Secret {
    /// A fresh secret from the operating system's random source.
    ///
    /// # Errors
    /// When the operating system has no randomness to give.
    pub fn generate() -> Result<Self, String> {
        let mut raw = [0u8; HEX_LEN / 2];
        getrandom::getrandom(&mut raw).map_err(|e| format!("no randomness for a session secret: {e}"))?;
        let mut s = [0u8; HEX_LEN];
        hex_into(&raw, &mut s);
        Ok(Self(s))
    }

    /// A secret as received (64 hex digits).
    pub fn parse(text: &str) -> Option<Self> {
        let mut raw = [0u8; HEX_LEN / 2];
        if !unhex(text.as_bytes(), &mut raw) {
            return None;
        }
        let mut s = [0u8; HEX_LEN];
        hex_into(&raw, &mut s);
        Some(Self(s))
    }

    /// The secret of session `session` of robot `robot` derived from a cluster key (this
    /// secret as the key): `hex(HMAC-SHA256(key, "pathvel-session\0" robot "\0" session))`.
    /// Services started with the same `--cluster-key` derive the same secret for an owned
    /// session, so a standby can take it over; without the key it is as unguessable as a random
    /// one.
    pub fn derive(&self, robot: &str, session: &str) -> Self {
        let mut m = self.mac();
        m.update(b"pathvel-session\0");
        m.update(robot.as_bytes());
        m.update(b"\0");
        m.update(session.as_bytes());
        let mut s = [0u8; HEX_LEN];
        hex_into(&m.finalize().into_bytes(), &mut s);
        Self(s)
    }

    /// The 64 hex digits.
    pub fn as_str(&self) -> &str {
        std::str::from_utf8(&self.0).unwrap_or_default()
    }

    fn mac(&self) -> HmacSha256 {
        // HMAC takes keys of any length: this cannot fail.
        HmacSha256::new_from_slice(&self.0).unwrap_or_else(|_| unreachable!("HMAC accepts any key length"))
    }

    /// The tag of `payload` (64 hex digits), written into `out` (no allocation).
    pub fn tag_into(&self, payload: &[u8], out: &mut [u8; HEX_LEN]) {
        let mut m = self.mac();
        m.update(payload);
        hex_into(&m.finalize().into_bytes(), out);
    }

    /// The tag of `payload` as text.
    pub fn tag(&self, payload: &[u8]) -> String {
        let mut out = [0u8; HEX_LEN];
        self.tag_into(payload, &mut out);
        String::from_utf8_lossy(&out).into_owned()
    }

    /// Whether `tag` (an attachment: 64 hex digits) is `payload`'s tag; constant time in the tag.
    pub fn verify(&self, payload: &[u8], tag: Option<&[u8]>) -> bool {
        let mut raw = [0u8; HEX_LEN / 2];
        let Some(tag) = tag else { return false };
        if !unhex(tag, &mut raw) {
            return false;
        }
        let mut m = self.mac();
        m.update(payload);
        m.verify_slice(&raw).is_ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The construction against Python's
    /// `hmac.new(b"a" * 64, b"payload", hashlib.sha256).hexdigest()` (an independent HMAC).
    #[test]
    fn tags_match_an_independent_hmac_and_forgeries_fail() {
        let s = Secret::parse(&"a".repeat(64)).unwrap();
        let tag = s.tag(b"payload");
        assert_eq!(tag, PYTHON_TAG);
        assert!(s.verify(b"payload", Some(tag.as_bytes())));
        assert!(s.verify(b"payload", Some(tag.to_uppercase().as_bytes())));
        assert!(!s.verify(b"payloae", Some(tag.as_bytes())));
        assert!(!s.verify(b"payload", None));
        assert!(!s.verify(b"payload", Some(&tag.as_bytes()[..63])));
        let other = Secret::generate().unwrap();
        assert_ne!(other, s);
        assert!(!other.verify(b"payload", Some(tag.as_bytes())));
        assert!(Secret::parse("xyz").is_none());
        assert_eq!(Secret::parse(other.as_str()), Some(other));
    }

    // python3 -c "import hmac, hashlib; print(hmac.new(b'a' * 64, b'payload', hashlib.sha256).hexdigest())"
    const PYTHON_TAG: &str = "dd8bc408c448598c36e14a1922d24ef3f78febf5a43b20165b3a1a5fc26d4182";
}
