//! Byte formats the fuzzer writes by hand: base64, the GLB container, and PNG files
//! (small valid ones, one whose header claims a huge image, and a decompression bomb).

const B64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Standard base64 with padding.
#[must_use]
pub fn base64_encode(data: &[u8]) -> String {
    let mut out = String::with_capacity(data.len().div_ceil(3) * 4);
    for chunk in data.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for i in 0..4 {
            if i <= chunk.len() {
                out.push(B64[((n >> (18 - 6 * i)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Decodes standard base64 (padding optional); `None` on any other character.
#[must_use]
pub fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(s.len() / 4 * 3);
    let (mut acc, mut bits) = (0u32, 0u32);
    for c in s.bytes() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            b'=' => continue,
            _ => return None,
        };
        acc = (acc << 6) | u32::from(v);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Some(out)
}

/// The payload of a base64 `data:` URI.
#[must_use]
pub fn data_uri_payload(uri: &str) -> Option<Vec<u8>> {
    let rest = uri.strip_prefix("data:")?;
    let (_, payload) = rest.split_once(";base64,")?;
    base64_decode(payload)
}

/// A base64 `data:` URI holding `data`.
#[must_use]
pub fn data_uri(mime: &str, data: &[u8]) -> String {
    format!("data:{mime};base64,{}", base64_encode(data))
}

const GLB_MAGIC: u32 = 0x4654_6c67;
const CHUNK_JSON: u32 = 0x4e4f_534a;
const CHUNK_BIN: u32 = 0x004e_4942;

/// A GLB file: the JSON chunk (padded with spaces) and an optional binary chunk (padded
/// with zeros).
#[must_use]
pub fn glb_pack(json: &[u8], bin: Option<&[u8]>) -> Vec<u8> {
    let pad = |n: usize| (4 - n % 4) % 4;
    let json_len = json.len() + pad(json.len());
    let bin_len = bin.map_or(0, |b| b.len() + pad(b.len()));
    let total = 12 + 8 + json_len + bin.map_or(0, |_| 8 + bin_len);
    let mut out = Vec::with_capacity(total);
    for v in [GLB_MAGIC, 2, total as u32, json_len as u32, CHUNK_JSON] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out.extend_from_slice(json);
    out.resize(20 + json_len, b' ');
    if let Some(b) = bin {
        out.extend_from_slice(&(bin_len as u32).to_le_bytes());
        out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
        out.extend_from_slice(b);
        out.resize(total, 0);
    }
    out
}

/// The JSON and binary chunks of a well-formed GLB file.
#[must_use]
pub fn glb_unpack(glb: &[u8]) -> Option<(Vec<u8>, Option<Vec<u8>>)> {
    let word = |at: usize| -> Option<u32> {
        Some(u32::from_le_bytes(glb.get(at..at + 4)?.try_into().ok()?))
    };
    if word(0)? != GLB_MAGIC {
        return None;
    }
    let json_len = word(12)? as usize;
    let json = glb.get(20..20 + json_len)?.to_vec();
    let bin_at = 20 + json_len;
    let bin = match (word(bin_at), word(bin_at + 4)) {
        (Some(len), Some(CHUNK_BIN)) => {
            Some(glb.get(bin_at + 8..bin_at + 8 + len as usize)?.to_vec())
        }
        _ => None,
    };
    Some((json, bin))
}

/// CRC-32 (ISO-HDLC, as PNG uses).
fn crc32(parts: &[&[u8]]) -> u32 {
    let mut crc = !0u32;
    for part in parts {
        for &b in *part {
            crc ^= u32::from(b);
            for _ in 0..8 {
                crc = if crc & 1 != 0 {
                    (crc >> 1) ^ 0xedb8_8320
                } else {
                    crc >> 1
                };
            }
        }
    }
    !crc
}

/// Adler-32 of `data`.
fn adler32(data: &[u8]) -> u32 {
    let (mut a, mut b) = (1u32, 0u32);
    for &x in data {
        a = (a + u32::from(x)) % 65521;
        b = (b + a) % 65521;
    }
    (b << 16) | a
}

fn png_chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    out.extend_from_slice(&crc32(&[kind, data]).to_be_bytes());
}

/// A PNG file: header fields as given, `zlib` as the whole image data.
fn png(width: u32, height: u32, bit_depth: u8, color_type: u8, zlib: &[u8]) -> Vec<u8> {
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::with_capacity(13);
    ihdr.extend_from_slice(&width.to_be_bytes());
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[bit_depth, color_type, 0, 0, 0]);
    png_chunk(&mut out, b"IHDR", &ihdr);
    png_chunk(&mut out, b"IDAT", zlib);
    png_chunk(&mut out, b"IEND", &[]);
    out
}

/// A zlib stream of `data` in stored (uncompressed) deflate blocks.
fn zlib_stored(data: &[u8]) -> Vec<u8> {
    let mut out = vec![0x78, 0x01];
    let mut chunks = data.chunks(65535).peekable();
    if chunks.peek().is_none() {
        out.extend_from_slice(&[1, 0, 0, 0xff, 0xff]);
    }
    while let Some(c) = chunks.next() {
        out.push(u8::from(chunks.peek().is_none()));
        let len = c.len() as u16;
        out.extend_from_slice(&len.to_le_bytes());
        out.extend_from_slice(&(!len).to_le_bytes());
        out.extend_from_slice(c);
    }
    out.extend_from_slice(&adler32(data).to_be_bytes());
    out
}

/// A valid `width` × `height` 8-bit RGB PNG with a colour pattern.
#[must_use]
pub fn small_png(width: u32, height: u32) -> Vec<u8> {
    let mut raw = Vec::new();
    for y in 0..height {
        raw.push(0);
        for x in 0..width {
            raw.extend_from_slice(&[(x * 40) as u8, (y * 40) as u8, ((x + y) * 20) as u8]);
        }
    }
    png(width, height, 8, 2, &zlib_stored(&raw))
}

/// A PNG whose header claims `width` × `height` 16-bit RGBA pixels but whose data holds
/// only a few bytes.
#[must_use]
pub fn huge_header_png(width: u32, height: u32) -> Vec<u8> {
    png(width, height, 16, 6, &zlib_stored(&[0; 64]))
}

/// Bits written least significant first, as deflate packs them.
struct Bits {
    out: Vec<u8>,
    used: u32,
}

impl Bits {
    fn bit(&mut self, b: u32) {
        if self.used == 0 {
            self.out.push(0);
        }
        if b != 0
            && let Some(last) = self.out.last_mut()
        {
            *last |= 1 << self.used;
        }
        self.used = (self.used + 1) % 8;
    }

    /// `n` bits of `v`, least significant first (header fields and extra bits).
    fn value(&mut self, v: u32, n: u32) {
        for i in 0..n {
            self.bit((v >> i) & 1);
        }
    }

    /// A Huffman code of `n` bits, most significant first.
    fn code(&mut self, c: u32, n: u32) {
        for i in (0..n).rev() {
            self.bit((c >> i) & 1);
        }
    }

    /// `n` zero bits.
    fn zeros(&mut self, n: u64) {
        let end = u64::from(self.used) + n;
        if self.used == 0 {
            self.out
                .resize(self.out.len() + end.div_ceil(8) as usize, 0);
        } else {
            let extra = end.saturating_sub(8).div_ceil(8) as usize;
            self.out.resize(self.out.len() + extra, 0);
        }
        self.used = (end % 8) as u32;
    }
}

/// A zlib stream of `n` zero bytes, about n / 1032 bytes long: one dynamic-Huffman block
/// whose codes make a length-258, distance-1 match two zero bits.
fn zlib_zeros(n: u64) -> Vec<u8> {
    let mut w = Bits {
        out: vec![0x78, 0x01],
        used: 0,
    };
    // Block header: final, dynamic Huffman; 286 literal/length codes, 2 distance codes,
    // 18 code-length codes.
    w.value(1, 1);
    w.value(2, 2);
    w.value(29, 5);
    w.value(1, 5);
    w.value(14, 4);
    // Code-length code lengths in deflate's order (16 17 18 0 8 7 9 6 10 5 11 4 12 3 13 2
    // 14 1): symbol 18 gets 1 bit, symbols 1 and 2 get 2 bits.
    let mut cl = [0u32; 18];
    cl[2] = 1;
    cl[15] = 2;
    cl[17] = 2;
    for l in cl {
        w.value(l, 3);
    }
    // Canonical code-length codes: 18 -> 0, 1 -> 10, 2 -> 11.
    let (sym1, sym2) = ((0b10, 2), (0b11, 2));
    let zeros_run = |w: &mut Bits, count: u32| {
        w.code(0, 1);
        w.value(count - 11, 7);
    };
    // Literal 0: 2 bits; 1..=255: none; 256 (end): 2 bits; 257..=284: none; 285: 1 bit.
    w.code(sym2.0, sym2.1);
    zeros_run(&mut w, 138);
    zeros_run(&mut w, 117);
    w.code(sym2.0, sym2.1);
    zeros_run(&mut w, 28);
    w.code(sym1.0, sym1.1);
    // Distance codes 0 and 1: 1 bit each.
    w.code(sym1.0, sym1.1);
    w.code(sym1.0, sym1.1);
    // Literal/length codes: 285 -> 0, 0 -> 10, 256 -> 11; distance 0 -> 0.
    if n > 0 {
        w.code(0b10, 2);
        let rest = n - 1;
        w.zeros(2 * (rest / 258));
        for _ in 0..rest % 258 {
            w.code(0b10, 2);
        }
    }
    w.code(0b11, 2);
    let mut out = w.out;
    let adler = ((n % 65521) << 16) | 1;
    out.extend_from_slice(&(adler as u32).to_be_bytes());
    out
}

/// Size of the decompression bomb the fuzzer uses: 14000 × 14000 grey pixels decode to
/// 196 MB and, as linear RGB f32, would take 2.35 GB (over the 2 GiB limit).
pub const BOMB_SIZE: &str = "14000x14000";

/// A decompression bomb: a valid `width` × `height` 8-bit grey PNG, every pixel 0, whose
/// data compresses about 1000:1.
#[must_use]
pub fn bomb_png(width: u32, height: u32) -> Vec<u8> {
    let raw = u64::from(height) * (u64::from(width) + 1);
    png(width, height, 8, 0, &zlib_zeros(raw))
}

/// Checks the hand-made formats against the decoders the library uses: a small bomb
/// decodes to all-zero pixels of its size, the other PNGs report their sizes, and base64
/// and GLB round-trip.
pub fn self_check() -> Result<(), String> {
    let bomb = image::load_from_memory(&bomb_png(300, 200))
        .map_err(|e| format!("the bomb PNG does not decode: {e}"))?;
    if (bomb.width(), bomb.height()) != (300, 200) || bomb.to_luma8().iter().any(|&p| p != 0) {
        return Err("the bomb PNG does not decode to 300 x 200 zeros".into());
    }
    let small = image::load_from_memory(&small_png(4, 4))
        .map_err(|e| format!("the small PNG does not decode: {e}"))?;
    if (small.width(), small.height()) != (4, 4) {
        return Err("the small PNG is not 4 x 4".into());
    }
    let huge = image::ImageReader::new(std::io::Cursor::new(huge_header_png(100_000, 70_000)))
        .with_guessed_format()
        .map_err(|e| e.to_string())?
        .into_dimensions()
        .map_err(|e| format!("the huge-header PNG's size cannot be read: {e}"))?;
    if huge != (100_000, 70_000) {
        return Err(format!("the huge-header PNG reports {huge:?}"));
    }
    for len in 0..8 {
        let data: Vec<u8> = (0..len).map(|i| (i * 37 + 200) as u8).collect();
        if base64_decode(&base64_encode(&data)).as_deref() != Some(&data[..]) {
            return Err(format!("base64 does not round-trip {len} bytes"));
        }
        let glb = glb_pack(b"{\"asset\":{}}", Some(&data));
        match glb_unpack(&glb) {
            Some((json, Some(bin)))
                if json.starts_with(b"{\"asset\":{}}") && bin.starts_with(&data) => {}
            _ => return Err(format!("GLB does not round-trip a {len}-byte chunk")),
        }
    }
    Ok(())
}
