//! The same random streams as `shoal.rng.stream` in Python: numpy's `SeedSequence`, the PCG64
//! bit generator and `Generator.normal`, reproduced draw for draw.
//!
//! A behaviour that draws random numbers (the Supporter's sphere variant) must draw the very same
//! numbers in either language, or the Rust and Python agents of one seed would diverge. So this
//! module follows numpy 2's algorithms exactly: `SeedSequence` entropy mixing (pool of four
//! 32-bit words), PCG64 (128-bit LCG, XSL-RR output) seeded from `generate_state(4, uint64)`,
//! and the 256-layer ziggurat for the standard normal with numpy's own tables (`ziggurat.rs`).
//! Stream keys are hashed as `shoal.rng` does: a string by BLAKE2b with an 8-byte digest, an
//! integer as its low and high 32-bit words.

mod ziggurat;

use blake2::digest::{Update, VariableOutput};
use blake2::Blake2bVar;

const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;
const XSHIFT: u32 = 16;
const POOL: usize = 4;

/// A key of a stream path: a component name or a non-negative integer (an agent id).
#[derive(Debug, Clone, Copy)]
pub enum Key<'a> {
    Name(&'a str),
    Int(u64),
}

fn key_words(key: Key) -> [u32; 2] {
    match key {
        Key::Int(v) => [(v & 0xffff_ffff) as u32, (v >> 32) as u32],
        Key::Name(name) => {
            let mut hasher = Blake2bVar::new(8).expect("8 is a valid BLAKE2b digest size");
            hasher.update(name.as_bytes());
            let mut digest = [0u8; 8];
            hasher.finalize_variable(&mut digest).expect("digest size matches");
            [
                u32::from_le_bytes(digest[..4].try_into().unwrap()),
                u32::from_le_bytes(digest[4..].try_into().unwrap()),
            ]
        }
    }
}

/// The 32-bit words of a non-negative integer, least significant first (at least one word).
fn int_words(mut value: u64) -> Vec<u32> {
    let mut out = vec![(value & 0xffff_ffff) as u32];
    value >>= 32;
    while value > 0 {
        out.push((value & 0xffff_ffff) as u32);
        value >>= 32;
    }
    out
}

fn hashmix(value: u32, hash_const: &mut u32) -> u32 {
    let mut value = value ^ *hash_const;
    *hash_const = hash_const.wrapping_mul(MULT_A);
    value = value.wrapping_mul(*hash_const);
    value ^ (value >> XSHIFT)
}

fn mix(x: u32, y: u32) -> u32 {
    let result = MIX_MULT_L.wrapping_mul(x).wrapping_sub(MIX_MULT_R.wrapping_mul(y));
    result ^ (result >> XSHIFT)
}

/// numpy's `SeedSequence(entropy=seed, spawn_key=words)`: its mixed pool.
fn seed_pool(seed: u64, spawn_key: &[u32]) -> [u32; POOL] {
    let mut entropy = int_words(seed);
    if !spawn_key.is_empty() && entropy.len() < POOL {
        entropy.resize(POOL, 0);
    }
    entropy.extend_from_slice(spawn_key);
    let mut pool = [0u32; POOL];
    let mut hash_const = INIT_A;
    for (i, slot) in pool.iter_mut().enumerate() {
        *slot = hashmix(entropy.get(i).copied().unwrap_or(0), &mut hash_const);
    }
    for src in 0..POOL {
        for dst in 0..POOL {
            if src != dst {
                pool[dst] = mix(pool[dst], hashmix(pool[src], &mut hash_const));
            }
        }
    }
    for &word in entropy.iter().skip(POOL) {
        for slot in pool.iter_mut() {
            *slot = mix(*slot, hashmix(word, &mut hash_const));
        }
    }
    pool
}

/// `SeedSequence.generate_state(n, uint64)`.
fn generate_state(pool: &[u32; POOL], n: usize) -> Vec<u64> {
    let mut hash_const = INIT_B;
    let words: Vec<u32> = (0..2 * n)
        .map(|i| {
            let mut v = pool[i % POOL] ^ hash_const;
            hash_const = hash_const.wrapping_mul(MULT_B);
            v = v.wrapping_mul(hash_const);
            v ^ (v >> XSHIFT)
        })
        .collect();
    words.chunks(2).map(|w| u64::from(w[0]) | (u64::from(w[1]) << 32)).collect()
}

const PCG_MULT: u128 = (2_549_297_995_355_413_924u128 << 64) + 4_865_540_595_714_422_341u128;

/// numpy's `Generator(PCG64(...))`, for the draws shoal's behaviours make.
#[derive(Debug, Clone)]
pub struct Generator {
    state: u128,
    inc: u128,
}

impl Generator {
    /// The stream `shoal.rng.stream(seed, *keys)` gives in Python.
    pub fn stream(seed: u64, keys: &[Key]) -> Self {
        let words: Vec<u32> = keys.iter().flat_map(|k| key_words(*k)).collect();
        let state = generate_state(&seed_pool(seed, &words), 4);
        let init_state = (u128::from(state[0]) << 64) | u128::from(state[1]);
        let init_seq = (u128::from(state[2]) << 64) | u128::from(state[3]);
        let mut rng = Generator { state: 0, inc: (init_seq << 1) | 1 };
        rng.step();
        rng.state = rng.state.wrapping_add(init_state);
        rng.step();
        rng
    }

    fn step(&mut self) {
        self.state = self.state.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
    }

    /// The next 64 random bits (PCG64's XSL-RR output of the advanced state).
    pub fn next_u64(&mut self) -> u64 {
        self.step();
        let s = self.state;
        (((s >> 64) as u64) ^ (s as u64)).rotate_right((s >> 122) as u32)
    }

    /// A uniform double in [0, 1), as `Generator.random()`.
    pub fn random(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// A standard normal draw, as `Generator.standard_normal()` (numpy's ziggurat).
    pub fn standard_normal(&mut self) -> f64 {
        const R: f64 = 3.654_152_885_361_008_8;
        const INV_R: f64 = 0.273_661_237_329_758_3;
        loop {
            let mut r = self.next_u64();
            let idx = (r & 0xff) as usize;
            r >>= 8;
            let sign = r & 1;
            let rabs = (r >> 1) & 0x000f_ffff_ffff_ffff;
            let layer = &ziggurat::LAYERS[idx];
            let mut x = rabs as f64 * layer.w;
            if sign == 1 {
                x = -x;
            }
            if rabs < layer.k {
                return x;
            }
            if idx == 0 {
                loop {
                    let xx = -INV_R * (-self.random()).ln_1p();
                    let yy = -(-self.random()).ln_1p();
                    if yy + yy > xx * xx {
                        return if (rabs >> 8) & 1 == 1 { -(R + xx) } else { R + xx };
                    }
                }
            }
            let f = (ziggurat::LAYERS[idx - 1].f - layer.f) * self.random() + layer.f;
            if f < (-0.5 * x * x).exp() {
                return x;
            }
        }
    }

    /// `Generator.normal(loc, scale)` for one draw.
    pub fn normal(&mut self, loc: f64, scale: f64) -> f64 {
        loc + scale * self.standard_normal()
    }

    /// `Generator.normal(loc, scale, size=3)`.
    pub fn normal3(&mut self, loc: f64, scale: f64) -> [f64; 3] {
        [self.normal(loc, scale), self.normal(loc, scale), self.normal(loc, scale)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Figures printed by numpy 2.4 (`shoal.rng.stream` and `np.random.default_rng`).
    #[test]
    fn draws_what_numpy_draws() {
        let mut rng = Generator::stream(42, &[]);
        assert_eq!(rng.random(), 0.7739560485559633);
        assert_eq!(rng.standard_normal(), -1.0399841062404955);
        assert_eq!(rng.normal(0.0, 0.05), 0.03752255979032287);
        let mut s = Generator::stream(0, &[Key::Name("supporter"), Key::Int(3)]);
        assert_eq!(s.normal3(0.0, 1.0), [-0.17695980772595438, -0.7881969304373709, -0.46833459448803005]);
        assert_eq!(s.normal3(0.0, 0.05), [0.021001316236146667, -0.05108386020275843, 0.010650545376476316]);
    }
}
