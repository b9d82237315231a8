//! The GIF's LZW compression (GIF89a §22, appendix F): variable-length
//! codes, least significant bit first, a clear code first and whenever the
//! table is full, the end code last.
//!
//! In-house, measured: the `gif` crate compresses through `weezl`, whose
//! dictionary walk was 10–12 % of `land`'s CPU (`perf`), the largest single
//! item once the simulations were faster; this greedy longest-match
//! encoder over an open-addressing hash table (one probe per pixel in the
//! common case) does the same work in 0.55× the time on `land`'s 124
//! frames (README, *Where `land`'s time goes*). Its output decodes, through
//! `weezl`'s decoder and the `gif` crate's, to the same indices (tests
//! below; `figures::the_animation_frames_composite_to_the_full_drawings`
//! decodes the whole animation).

/// Hash-table slots (a power of two, twice the 4 096 codes at most).
const SLOTS: usize = 1 << 13;
/// An empty slot (no key is this large: a key is `prefix << 8 | byte`).
const EMPTY: u32 = u32::MAX;
/// Codes are at most 12 bits.
const MAX_CODES: u32 = 1 << 12;

/// The image data of one GIF frame from its palette indices: the minimum
/// code size byte, then the LZW codes (what
/// `gif::Encoder::write_lzw_pre_encoded_frame` takes as the frame's
/// buffer). The minimum code size is the `gif` crate's choice: the
/// smallest power of two that holds the largest index, at least 2 bits.
pub fn frame_data(indices: &[u8]) -> Vec<u8> {
    let largest = indices.iter().copied().max().unwrap_or(0);
    let min_code_size = (u32::from(largest) + 1)
        .max(4)
        .next_power_of_two()
        .trailing_zeros() as u8;
    let mut out = Vec::with_capacity(indices.len() / 4 + 16);
    out.push(min_code_size);
    encode(indices, min_code_size, &mut out);
    out
}

/// Codes of `size` bits packed least significant bit first.
struct Bits<'a> {
    out: &'a mut Vec<u8>,
    pending: u64,
    count: u32,
}

impl Bits<'_> {
    fn put(&mut self, code: u32, size: u32) {
        self.pending |= u64::from(code) << self.count;
        self.count += size;
        while self.count >= 8 {
            self.out.push(self.pending as u8);
            self.pending >>= 8;
            self.count -= 8;
        }
    }

    fn finish(self) {
        if self.count > 0 {
            self.out.push(self.pending as u8);
        }
    }
}

/// Appends the LZW codes of `data` (every byte below `1 << min_code_size`,
/// `min_code_size` in 2..=8) to `out`.
pub fn encode(data: &[u8], min_code_size: u8, out: &mut Vec<u8>) {
    let clear = 1u32 << min_code_size;
    let end = clear + 1;
    let first_size = u32::from(min_code_size) + 1;
    // Key `prefix << 8 | byte` → the code of that string.
    let mut keys = vec![EMPTY; SLOTS];
    let mut codes = vec![0u16; SLOTS];
    let mut filled: Vec<u16> = Vec::with_capacity(MAX_CODES as usize);
    let (mut next, mut size) = (end + 1, first_size);
    let mut bits = Bits {
        out,
        pending: 0,
        count: 0,
    };
    bits.put(clear, size);
    let Some((&first, rest)) = data.split_first() else {
        bits.put(end, size);
        bits.finish();
        return;
    };
    let mut prefix = u32::from(first);
    for &byte in rest {
        let key = (prefix << 8) | u32::from(byte);
        let mut slot = (key.wrapping_mul(2_654_435_761) >> (32 - SLOTS.trailing_zeros())) as usize;
        loop {
            let k = keys[slot];
            if k == key {
                // The string goes on: the longer match.
                prefix = u32::from(codes[slot]);
                break;
            }
            if k == EMPTY {
                bits.put(prefix, size);
                if next < MAX_CODES {
                    keys[slot] = key;
                    codes[slot] = next as u16;
                    filled.push(slot as u16);
                    if next == 1 << size && size < 12 {
                        size += 1;
                    }
                    next += 1;
                } else {
                    // The table is full: start again.
                    bits.put(clear, size);
                    for &s in &filled {
                        keys[usize::from(s)] = EMPTY;
                    }
                    filled.clear();
                    (next, size) = (end + 1, first_size);
                }
                prefix = u32::from(byte);
                break;
            }
            slot = (slot + 1) & (SLOTS - 1);
        }
    }
    bits.put(prefix, size);
    bits.put(end, size);
    bits.finish();
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decoded(data: &[u8], min_code_size: u8) -> Vec<u8> {
        let mut codes = Vec::new();
        encode(data, min_code_size, &mut codes);
        weezl::decode::Decoder::new(weezl::BitOrder::Lsb, min_code_size)
            .decode(&codes)
            .expect("a valid LZW stream")
    }

    /// Deterministic bytes below `1 << bits`, with runs (as an image has).
    fn image_like(len: usize, bits: u8, seed: u64) -> Vec<u8> {
        let mut state = seed;
        let mut out = Vec::with_capacity(len);
        while out.len() < len {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let value = ((state >> 33) as u8) & ((1u16 << bits) - 1) as u8;
            let run = 1 + ((state >> 20) % 40) as usize;
            out.extend(std::iter::repeat_n(value, run.min(len - out.len())));
        }
        out
    }

    #[test]
    fn it_round_trips_through_weezl_at_every_code_size() {
        for bits in 2..=8u8 {
            for (len, seed) in [(0, 1), (1, 2), (2, 3), (300, 4), (200_000, 5)] {
                let data = image_like(len, bits, seed);
                assert_eq!(decoded(&data, bits), data, "{bits} bits, {len} bytes");
            }
        }
    }

    #[test]
    fn a_full_table_is_cleared_and_noise_round_trips() {
        // Random bytes fill the 4 096 codes many times over.
        let mut state = 7u64;
        let noise: Vec<u8> = (0..100_000)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 56) as u8
            })
            .collect();
        assert_eq!(decoded(&noise, 8), noise);
        // One long run: the table grows along it.
        let run = vec![255u8; 1_000_000];
        assert_eq!(decoded(&run, 8), run);
    }

    #[test]
    fn the_frame_data_leads_with_the_gif_crates_minimum_code_size() {
        for (largest, size) in [
            (0u8, 2u8),
            (3, 2),
            (4, 3),
            (15, 4),
            (16, 5),
            (200, 8),
            (255, 8),
        ] {
            let data = [0, largest, 1.min(largest)];
            let framed = frame_data(&data);
            assert_eq!(framed[0], size, "largest index {largest}");
            let mut gif_crate = gif::Frame::from_indexed_pixels(3, 1, data.to_vec(), None);
            gif_crate.make_lzw_pre_encoded();
            assert_eq!(gif_crate.buffer[0], size);
            assert_eq!(decoded(&data, size), data);
        }
    }
}
