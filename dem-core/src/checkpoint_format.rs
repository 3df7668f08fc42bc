//! The binary checkpoint file: a fixed header that guards a CBOR payload.
//!
//! A checkpoint of a full banana stem (0.4 million particles, a million bonds) is a few
//! hundred megabytes; JSON made it slow, large and easy to damage without notice. The file
//! is a 48-byte little-endian header followed by the payload:
//!
//! | bytes | field | why |
//! |-------|-------|-----|
//! | 0..8 | magic `\x89DEMCKPT` | not a checkpoint at all (the first byte is not ASCII, so a text-mode copy shows) |
//! | 8..12 | format version (u32) | a layout this build cannot read |
//! | 12..16 | reserved, 0 (u32) | room for flags; anything else is damage |
//! | 16..24 | scene hash (u64, [`Scene::hash`](crate::Scene::hash)) | a checkpoint of another scene |
//! | 24..32 | payload length (u64) | a truncated or extended file |
//! | 32..40 | payload checksum (u64, XXH64, seed 0) | flipped bits anywhere in the payload |
//! | 40..48 | header checksum (u64, XXH64 of bytes 0..40) | flipped bits in the header itself |
//!
//! The payload is CBOR (RFC 8949, through `ciborium`): self-describing, so structs are maps
//! by field name and a field added later with `#[serde(default)]` still reads old files;
//! floats are stored in the shortest form that gives the same bits back, so a restored run
//! is bit-identical. Provider states ([`ProviderState`]) are CBOR byte strings nested in
//! it. [`open`] checks the header against the bytes; what the payload says is checked by
//! the reader that decodes it (`Simulation::restore_checkpoint` checks every value).
//!
//! ```
//! use dem_core::checkpoint_format::{open, seal, decode, encode};
//! let payload = encode(&vec![1.5f64, -0.0, 3.0]).unwrap();
//! let file = seal(42, &payload);
//! let (header, body) = open(&file).unwrap();
//! assert_eq!(header.scene_hash, 42);
//! assert_eq!(decode::<Vec<f64>>(body).unwrap()[1].to_bits(), (-0.0f64).to_bits());
//! let mut bad = file.clone();
//! *bad.last_mut().unwrap() ^= 1;
//! assert!(open(&bad).unwrap_err().contains("checksum"));
//! ```

use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// First bytes of every checkpoint file.
pub const MAGIC: [u8; 8] = *b"\x89DEMCKPT";

/// The format version this build writes and reads. Bump it for a payload change that an
/// older build must refuse (a field whose absence would silently change results); a new
/// optional field with `#[serde(default)]` needs no bump.
pub const VERSION: u32 = 2;

/// Length of the header [bytes].
pub const HEADER_LEN: usize = 48;

/// The header of a checkpoint file, as read or to be written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    /// Format version ([`VERSION`] when written by this build).
    pub version: u32,
    /// Reserved (0).
    pub reserved: u32,
    /// [`Scene::hash`](crate::Scene::hash) of the scene that wrote the checkpoint.
    pub scene_hash: u64,
    /// Length of the payload that follows the header [bytes].
    pub payload_len: u64,
    /// [`xxh64`] of the payload.
    pub checksum: u64,
}

impl Header {
    /// The header for `payload` of the scene with hash `scene_hash`.
    pub fn for_payload(scene_hash: u64, payload: &[u8]) -> Header {
        Header { version: VERSION, reserved: 0, scene_hash, payload_len: payload.len() as u64, checksum: xxh64(payload, 0) }
    }

    /// The header bytes, ending with their own checksum.
    pub fn to_bytes(&self) -> [u8; HEADER_LEN] {
        let mut b = [0u8; HEADER_LEN];
        b[0..8].copy_from_slice(&MAGIC);
        b[8..12].copy_from_slice(&self.version.to_le_bytes());
        b[12..16].copy_from_slice(&self.reserved.to_le_bytes());
        b[16..24].copy_from_slice(&self.scene_hash.to_le_bytes());
        b[24..32].copy_from_slice(&self.payload_len.to_le_bytes());
        b[32..40].copy_from_slice(&self.checksum.to_le_bytes());
        let own = xxh64(&b[0..40], 0);
        b[40..48].copy_from_slice(&own.to_le_bytes());
        b
    }
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    let mut a = [0u8; 4];
    a.copy_from_slice(&b[at..at + 4]);
    u32::from_le_bytes(a)
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(a)
}

/// A whole checkpoint file: header and payload (for tests and tools; the simulation writes
/// the two parts without joining them).
pub fn seal(scene_hash: u64, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
    out.extend_from_slice(&Header::for_payload(scene_hash, payload).to_bytes());
    out.extend_from_slice(payload);
    out
}

/// Checks the header of a checkpoint file against its bytes (magic, version, reserved
/// field, header checksum, length, payload checksum) and returns it with the payload.
///
/// Every message says what is wrong and what to do. The scene hash is returned, not
/// checked: the caller knows which scene it expects.
pub fn open(bytes: &[u8]) -> Result<(Header, &[u8]), String> {
    let header = parse_header(bytes)?;
    let body = &bytes[HEADER_LEN..];
    check_payload_len(&header, body.len() as u64)?;
    let found = xxh64(body, 0);
    if found != header.checksum {
        return Err(checksum_mismatch(header.checksum, found));
    }
    Ok((header, body))
}

const FILE_DAMAGED: &str = "the file is damaged; resume from another checkpoint or rerun from the start";

/// The header at the start of `bytes` (a whole file, or at least its first
/// [`HEADER_LEN`] bytes), checked against itself: magic, version, reserved field and
/// its own checksum. `bytes` shorter than the header is a truncated file.
fn parse_header(bytes: &[u8]) -> Result<Header, String> {
    if bytes.len() < MAGIC.len() && MAGIC.starts_with(bytes) {
        return Err(format!("truncated: {} bytes, shorter than the {HEADER_LEN}-byte header; {FILE_DAMAGED}", bytes.len()));
    }
    if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
        return Err(format!(
            "wrong magic bytes: not a binary DEM checkpoint (it starts with {:?}; a JSON checkpoint of an older version \
             cannot be resumed by this build, rerun from the start)",
            String::from_utf8_lossy(&bytes[..bytes.len().min(8)])
        ));
    }
    if bytes.len() < HEADER_LEN {
        return Err(format!("truncated: {} bytes, shorter than the {HEADER_LEN}-byte header; {FILE_DAMAGED}", bytes.len()));
    }
    let version = u32_at(bytes, 8);
    let reserved = u32_at(bytes, 12);
    let scene_hash = u64_at(bytes, 16);
    let payload_len = u64_at(bytes, 24);
    let checksum = u64_at(bytes, 32);
    let own = u64_at(bytes, 40);
    if xxh64(&bytes[0..40], 0) != own {
        if version != VERSION {
            return Err(format!(
                "unknown format version {version} (this build reads version {VERSION}); resume with the build that wrote it, \
                 or the header is damaged"
            ));
        }
        return Err(format!("header checksum mismatch: {FILE_DAMAGED}"));
    }
    if version != VERSION {
        return Err(format!("unknown format version {version}: this build reads version {VERSION}; resume with the build that wrote it"));
    }
    if reserved != 0 {
        return Err(format!("reserved header field is {reserved}, not 0: written by a newer build or {FILE_DAMAGED}"));
    }
    Ok(Header { version, reserved, scene_hash, payload_len, checksum })
}

/// The payload that follows the header must be exactly as long as the header says.
fn check_payload_len(header: &Header, found: u64) -> Result<(), String> {
    let want = header.payload_len;
    if found < want {
        return Err(format!("truncated: the header announces {want} payload bytes, the file holds {found}; {FILE_DAMAGED}"));
    }
    if found > want {
        return Err(format!("{} trailing bytes after the {want}-byte payload; {FILE_DAMAGED}", found - want));
    }
    Ok(())
}

fn checksum_mismatch(want: u64, found: u64) -> String {
    format!("payload checksum mismatch (header {want:016x}, payload {found:016x}): {FILE_DAMAGED}")
}

/// A checkpoint file opened for decoding straight from disk, so that its bytes are
/// never all in memory beside the state they decode to (a 20k-particle bed: 10 MB
/// less at the restore's peak).
///
/// [`open_file`](Self::open_file) checks the header and the file's length;
/// [`decode`](Self::decode) hashes the payload as it decodes it and checks the
/// checksum before it returns a value, so a damaged file is still refused whole.
///
/// ```
/// use dem_core::checkpoint_format::{encode, seal, CheckpointFile};
/// let path = std::env::temp_dir().join(format!("ckpt-doc-{}", std::process::id()));
/// std::fs::write(&path, seal(7, &encode(&vec![2.5f64; 1000]).unwrap())).unwrap();
/// let file = CheckpointFile::open_file(&path).unwrap();
/// assert_eq!(file.header().scene_hash, 7);
/// assert_eq!(file.decode::<Vec<f64>>().unwrap()[999], 2.5);
/// std::fs::remove_file(&path).unwrap();
/// ```
pub struct CheckpointFile {
    header: Header,
    file: std::fs::File,
}

/// Why [`CheckpointFile::decode`] gave no value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PayloadError {
    /// The bytes are not those that were written (checksum, length, a read error): the
    /// message is complete.
    Damaged(String),
    /// The bytes are as written but do not decode as the value asked for (another
    /// layout, an older or newer build): what the decoder said.
    Invalid(String),
}

impl CheckpointFile {
    /// Opens `path` and checks its header and length. Every message says what is wrong
    /// and what to do.
    pub fn open_file(path: &std::path::Path) -> Result<CheckpointFile, String> {
        use std::io::Read;
        let cannot = |e: std::io::Error| format!("cannot read: {e}; check the path and permissions");
        let mut file = std::fs::File::open(path).map_err(cannot)?;
        let len = file.metadata().map_err(cannot)?.len();
        let mut head = Vec::with_capacity(HEADER_LEN);
        (&mut file).take(HEADER_LEN as u64).read_to_end(&mut head).map_err(cannot)?;
        let header = parse_header(&head)?;
        check_payload_len(&header, len - HEADER_LEN as u64)?;
        Ok(CheckpointFile { header, file })
    }

    /// The checked header.
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// Decodes the payload as exactly one `T`, hashing it on the way; the value is
    /// returned only if the checksum matches and no byte is left over. A payload that
    /// fails to decode is hashed to its end, so damage is told apart from a layout this
    /// build cannot read.
    pub fn decode<T: DeserializeOwned>(self) -> Result<T, PayloadError> {
        use std::io::Read;
        let len = self.header.payload_len;
        let mut reader = Hashing { inner: std::io::BufReader::with_capacity(1 << 16, self.file.take(len)), hash: Xxh64::new(0), read: 0 };
        let value = ciborium::de::from_reader::<T, _>(&mut reader);
        let consumed = reader.read;
        let rest = std::io::copy(&mut reader, &mut std::io::sink())
            .map_err(|e| PayloadError::Damaged(format!("cannot read the payload: {e}; check the file and the disk")))?;
        if reader.read != len {
            return Err(PayloadError::Damaged(format!("truncated while reading: {} of {len} payload bytes; {FILE_DAMAGED}", reader.read)));
        }
        let found = reader.hash.finish();
        if found != self.header.checksum {
            return Err(PayloadError::Damaged(checksum_mismatch(self.header.checksum, found)));
        }
        let value = value.map_err(|e| PayloadError::Invalid(describe(e, len as usize)))?;
        if rest > 0 {
            return Err(PayloadError::Invalid(format!("{rest} bytes left after the encoded value (of {consumed} read)")));
        }
        Ok(value)
    }
}

/// A reader that hashes what passes through it.
struct Hashing<R> {
    inner: R,
    hash: Xxh64,
    read: u64,
}

impl<R: std::io::Read> std::io::Read for Hashing<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.hash.update(&buf[..n]);
        self.read += n as u64;
        Ok(n)
    }
}

/// Encodes `value` as CBOR.
pub fn encode<T: Serialize + ?Sized>(value: &T) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    ciborium::ser::into_writer(value, &mut out).map_err(|e| format!("cannot encode: {e}"))?;
    Ok(out)
}

/// Decodes CBOR bytes that must hold exactly one `T` (no trailing bytes).
///
/// Safe on any input: lengths in the data never make it allocate more than the bytes it
/// reads (serde caps pre-allocation), nesting is limited, and errors are returned.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, String> {
    let mut reader = bytes;
    let value = ciborium::de::from_reader(&mut reader).map_err(|e| describe(e, bytes.len()))?;
    if !reader.is_empty() {
        return Err(format!("{} bytes left after the encoded value", reader.len()));
    }
    Ok(value)
}

fn describe(e: ciborium::de::Error<std::io::Error>, len: usize) -> String {
    match e {
        ciborium::de::Error::Io(e) => format!("ends early ({e}) in {len} bytes"),
        ciborium::de::Error::Syntax(at) => format!("invalid CBOR at byte {at}"),
        ciborium::de::Error::Semantic(at, m) => match at {
            Some(at) => format!("{m} (at byte {at})"),
            None => m,
        },
        ciborium::de::Error::RecursionLimitExceeded => "nested too deeply".to_string(),
    }
}

/// A generic CBOR value: tests and tools decode a payload into it, change a field and
/// encode it again (see [`decode`], [`encode`]).
pub type Value = ciborium::Value;

/// The checkpointed state of one force provider: CBOR bytes, stored as a byte string in
/// the checkpoint payload.
///
/// Encoding straight to bytes (instead of through a `serde_json::Value` tree) keeps a
/// million bonds at a few tens of bytes each. Make one with [`ProviderState::encode`] and
/// read it with [`ProviderState::decode`].
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ProviderState(Vec<u8>);

impl ProviderState {
    /// The state of a provider that keeps none.
    pub fn none() -> Self {
        ProviderState(Vec::new())
    }

    /// The state `value`, encoded.
    pub fn encode<T: Serialize + ?Sized>(value: &T) -> Result<Self, String> {
        encode(value).map(ProviderState)
    }

    /// The state as `T`; the message says why it cannot be read.
    pub fn decode<T: DeserializeOwned>(&self) -> Result<T, String> {
        decode(&self.0)
    }

    /// True for the state of a provider that keeps none.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The encoded bytes.
    pub fn as_bytes(&self) -> &[u8] {
        &self.0
    }

    /// A state from encoded bytes (as stored).
    pub fn from_bytes(bytes: Vec<u8>) -> Self {
        ProviderState(bytes)
    }
}

impl Serialize for ProviderState {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(&self.0)
    }
}

impl<'de> Deserialize<'de> for ProviderState {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Bytes;
        impl<'de> serde::de::Visitor<'de> for Bytes {
            type Value = ProviderState;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a byte string (a provider state)")
            }
            fn visit_bytes<E: serde::de::Error>(self, v: &[u8]) -> Result<ProviderState, E> {
                Ok(ProviderState(v.to_vec()))
            }
            fn visit_byte_buf<E: serde::de::Error>(self, v: Vec<u8>) -> Result<ProviderState, E> {
                Ok(ProviderState(v))
            }
        }
        d.deserialize_byte_buf(Bytes)
    }
}

const P1: u64 = 0x9E37_79B1_85EB_CA87;
const P2: u64 = 0xC2B2_AE3D_27D4_EB4F;
const P3: u64 = 0x1656_67B1_9E37_79F9;
const P4: u64 = 0x85EB_CA77_C2B2_AE63;
const P5: u64 = 0x27D4_EB2F_1656_67C5;

#[inline]
fn round(acc: u64, input: u64) -> u64 {
    acc.wrapping_add(input.wrapping_mul(P2)).rotate_left(31).wrapping_mul(P1)
}

#[inline]
fn merge(acc: u64, val: u64) -> u64 {
    (acc ^ round(0, val)).wrapping_mul(P1).wrapping_add(P4)
}

/// XXH64 of `bytes` with `seed` (Yann Collet's xxHash, 64-bit): the payload checksum.
///
/// Chosen over FNV-1a for speed (four independent lanes of 8-byte words: several GB/s, so
/// hashing a 300 MB checkpoint costs a small fraction of encoding it) with full avalanche,
/// so any flipped bit changes the sum. [`Xxh64`] gives the same sum in pieces.
pub fn xxh64(bytes: &[u8], seed: u64) -> u64 {
    let mut h = Xxh64::new(seed);
    h.update(bytes);
    h.finish()
}

fn word(b: &[u8]) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[..8]);
    u64::from_le_bytes(a)
}

/// [`xxh64`] fed in pieces, for a payload read from disk: the four lanes run over
/// 32-byte stripes, and up to 31 bytes wait in `pending` for the next piece.
#[derive(Clone, Debug)]
pub struct Xxh64 {
    seed: u64,
    lanes: [u64; 4],
    pending: [u8; 32],
    npending: usize,
    len: u64,
}

impl Xxh64 {
    /// A hasher with nothing fed yet.
    pub fn new(seed: u64) -> Self {
        let lanes = [seed.wrapping_add(P1).wrapping_add(P2), seed.wrapping_add(P2), seed, seed.wrapping_sub(P1)];
        Xxh64 { seed, lanes, pending: [0; 32], npending: 0, len: 0 }
    }

    fn stripe(&mut self, s: &[u8]) {
        for (k, v) in self.lanes.iter_mut().enumerate() {
            *v = round(*v, word(&s[8 * k..]));
        }
    }

    /// Feeds the next `bytes`.
    pub fn update(&mut self, mut bytes: &[u8]) {
        self.len += bytes.len() as u64;
        if self.npending > 0 {
            let take = (32 - self.npending).min(bytes.len());
            self.pending[self.npending..self.npending + take].copy_from_slice(&bytes[..take]);
            self.npending += take;
            bytes = &bytes[take..];
            if self.npending < 32 {
                return;
            }
            let full = self.pending;
            self.stripe(&full);
            self.npending = 0;
        }
        let mut stripes = bytes.chunks_exact(32);
        for s in &mut stripes {
            self.stripe(s);
        }
        let rest = stripes.remainder();
        self.pending[..rest.len()].copy_from_slice(rest);
        self.npending = rest.len();
    }

    /// The sum of everything fed.
    pub fn finish(&self) -> u64 {
        let v = self.lanes;
        let mut h = if self.len >= 32 {
            let mut h =
                v[0].rotate_left(1).wrapping_add(v[1].rotate_left(7)).wrapping_add(v[2].rotate_left(12)).wrapping_add(v[3].rotate_left(18));
            for x in v {
                h = merge(h, x);
            }
            h
        } else {
            self.seed.wrapping_add(P5)
        };
        h = h.wrapping_add(self.len);
        let mut rest = &self.pending[..self.npending];
        while rest.len() >= 8 {
            h = (h ^ round(0, word(rest))).rotate_left(27).wrapping_mul(P1).wrapping_add(P4);
            rest = &rest[8..];
        }
        if rest.len() >= 4 {
            let mut a = [0u8; 4];
            a.copy_from_slice(&rest[..4]);
            h = (h ^ (u32::from_le_bytes(a) as u64).wrapping_mul(P1)).rotate_left(23).wrapping_mul(P2).wrapping_add(P3);
            rest = &rest[4..];
        }
        for &b in rest {
            h = (h ^ (b as u64).wrapping_mul(P5)).rotate_left(11).wrapping_mul(P1);
        }
        h ^= h >> 33;
        h = h.wrapping_mul(P2);
        h ^= h >> 29;
        h = h.wrapping_mul(P3);
        h ^ (h >> 32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xxh64_matches_reference_vectors() {
        assert_eq!(xxh64(b"", 0), 0xEF46_DB37_51D8_E999);
        assert_eq!(xxh64(b"a", 0), 0xD24E_C4F1_A98C_6E5B);
        assert_eq!(xxh64(b"abc", 0), 0x44BC_2CF5_AD77_0999);
        // 71 bytes: the four-lane loop, the 8-, 4- and 1-byte tails.
        let long = b"This code is derived from software contributed to The DragonFly Project";
        assert_eq!(xxh64(long, 0x4d61_7474_446c_6c6e), 0x103c_241e_eddc_8d32);
    }

    #[test]
    fn xxh64_in_pieces_is_xxh64_at_once() {
        let bytes: Vec<u8> = (0..200u32).map(|k| (k * 37 % 251) as u8).collect();
        for len in [0, 1, 31, 32, 33, 63, 64, 65, 200] {
            let whole = xxh64(&bytes[..len], 9);
            for cut in [1, 3, 8, 31, 32, 33, 50] {
                let mut h = Xxh64::new(9);
                for piece in bytes[..len].chunks(cut) {
                    h.update(piece);
                }
                assert_eq!(h.finish(), whole, "{len} bytes fed {cut} at a time");
            }
        }
    }

    #[test]
    fn a_file_is_refused_whole_as_its_bytes_are() {
        let dir = std::env::temp_dir().join(format!("ckpt-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.bin");
        let payload = encode(&(vec![1.25f64; 3000], "x")).unwrap();
        let file = seal(3, &payload);
        let read = |bytes: &[u8]| -> Result<(Vec<f64>, String), String> {
            std::fs::write(&path, bytes).unwrap();
            let f = CheckpointFile::open_file(&path)?;
            f.decode().map_err(|e| match e {
                PayloadError::Damaged(m) | PayloadError::Invalid(m) => m,
            })
        };
        assert_eq!(read(&file).unwrap().0.len(), 3000);
        // The same verdict as `open` on the bytes in memory, for a flip and a cut anywhere.
        for k in (0..file.len()).step_by(97).chain([0, 20, 47, 48, file.len() - 1]) {
            let mut bad = file.clone();
            bad[k] ^= 0x04;
            let (mem, disk) = (open(&bad).map(|_| ()), read(&bad).map(|_| ()));
            assert!(mem.is_err() && disk.is_err(), "a flip at byte {k}: in memory {mem:?}, from disk {disk:?}");
        }
        for cut in [0, 5, 8, 47, 48, 100, file.len() - 1] {
            assert_eq!(read(&file[..cut]).unwrap_err(), open(&file[..cut]).unwrap_err(), "a cut at {cut}");
        }
        // A payload that decodes but is not the value asked for: told apart from damage.
        std::fs::write(&path, seal(3, &encode(&"text").unwrap())).unwrap();
        let e = CheckpointFile::open_file(&path).unwrap().decode::<Vec<f64>>().unwrap_err();
        assert!(matches!(e, PayloadError::Invalid(_)), "{e:?}");
        // Trailing bytes inside the announced payload.
        let mut long = encode(&vec![1.0f64]).unwrap();
        long.push(0);
        std::fs::write(&path, seal(3, &long)).unwrap();
        let e = CheckpointFile::open_file(&path).unwrap().decode::<Vec<f64>>().unwrap_err();
        assert!(matches!(&e, PayloadError::Invalid(m) if m.contains("1 bytes left")), "{e:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn every_header_byte_is_guarded() {
        let file = seal(7, &encode(&(1u32, "x")).unwrap());
        assert!(open(&file).is_ok());
        for k in 0..HEADER_LEN {
            let mut bad = file.clone();
            bad[k] ^= 0x10;
            assert!(open(&bad).is_err(), "a flip at header byte {k} was accepted");
        }
        for cut in 0..file.len() {
            assert!(open(&file[..cut]).is_err(), "a cut at {cut} was accepted");
        }
    }

    #[test]
    fn provider_state_is_a_byte_string() {
        let s = ProviderState::encode(&vec![1u64, 2, 3]).unwrap();
        let bytes = encode(&vec![s.clone(), ProviderState::none()]).unwrap();
        let back: Vec<ProviderState> = decode(&bytes).unwrap();
        assert_eq!(back[0], s);
        assert!(back[1].is_empty());
        assert_eq!(back[0].decode::<Vec<u64>>().unwrap(), vec![1, 2, 3]);
        assert!(decode::<Vec<ProviderState>>(&bytes[..bytes.len() - 1]).is_err());
    }
}
