//! The context's hashing: a fixed, fast 64-bit hasher (no per-process seed, so the
//! same content gives the same key in every run), the maps and sets keyed with it, the
//! [`ContentKey`] trait with its impls for plain values, and [`Shared`], the
//! copy-on-write handle that caches an element's key.

use std::hash::Hasher;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

/// FNV-1a over 8-byte words: deterministic and several times faster than byte-wise.
pub struct KeyHasher(u64);

impl Default for KeyHasher {
    fn default() -> KeyHasher {
        KeyHasher(0xcbf2_9ce4_8422_2325)
    }
}

impl Hasher for KeyHasher {
    fn write(&mut self, bytes: &[u8]) {
        let mut chunks = bytes.chunks_exact(8);
        for c in &mut chunks {
            let w = u64::from_le_bytes(c.try_into().expect("8 bytes"));
            self.0 = (self.0 ^ w).wrapping_mul(0x0100_0000_01b3).rotate_left(23);
        }
        for &b in chunks.remainder() {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    }

    fn finish(&self) -> u64 {
        // Murmur3's finaliser: the multiply-xor rounds above carry a byte into the high
        // bits only, and hash tables index with the low ones (ids of a few bytes
        // collided in whole runs of buckets).
        let mut h = self.0;
        h ^= h >> 33;
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^= h >> 33;
        h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
        h ^ h >> 33
    }
}

/// A copy-on-write handle to a graph element: shared by the graphs cloned from one
/// another until one changes it, with its content key cached, so that an element is
/// copied and hashed when it changes, not with every clone and at every repetition of
/// the passes. Read through `Deref`; change through [`Shared::make_mut`], which forgets
/// the key.
pub struct Shared<T> {
    value: Arc<T>,
    // 0: not computed yet.
    key: AtomicU64,
    // The generation of the Knowledge that found nothing left to fill in the element
    // (0: none): a pass that rescans every entity at every application skips those
    // that K has nothing more for, until one changes.
    settled: AtomicU64,
}

impl<T> Shared<T> {
    /// Wraps `value`.
    pub fn new(value: T) -> Shared<T> {
        Shared {
            value: Arc::new(value),
            key: AtomicU64::new(0),
            settled: AtomicU64::new(0),
        }
    }

    /// Whether the Knowledge of `generation` found nothing left to fill in this element
    /// since it last changed.
    pub fn settled_in(&self, generation: u64) -> bool {
        self.settled.load(Relaxed) == generation
    }

    /// Remembers that the Knowledge of `generation` found nothing left to fill in.
    pub fn mark_settled(&self, generation: u64) {
        self.settled.store(generation, Relaxed);
    }
}

impl<T> Shared<T> {
    /// Where the element lives: equal for holders that share it. While one holder keeps
    /// it, another's change makes a copy (a new address), so an address unchanged since
    /// a kept copy means the element is unchanged.
    pub fn as_ptr(&self) -> *const T {
        Arc::as_ptr(&self.value)
    }
}

impl<T: Clone> Shared<T> {
    /// The element to change: this holder's own copy, its cached key forgotten.
    pub fn make_mut(&mut self) -> &mut T {
        *self.key.get_mut() = 0;
        *self.settled.get_mut() = 0;
        Arc::make_mut(&mut self.value)
    }
}

impl<T> From<T> for Shared<T> {
    fn from(value: T) -> Shared<T> {
        Shared::new(value)
    }
}

impl<T> std::ops::Deref for Shared<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.value
    }
}

impl<T> Clone for Shared<T> {
    fn clone(&self) -> Shared<T> {
        Shared {
            value: self.value.clone(),
            key: AtomicU64::new(self.key.load(Relaxed)),
            settled: AtomicU64::new(self.settled.load(Relaxed)),
        }
    }
}

impl<T: PartialEq> PartialEq for Shared<T> {
    fn eq(&self, other: &Shared<T>) -> bool {
        Arc::ptr_eq(&self.value, &other.value) || *self.value == *other.value
    }
}

impl<T: std::fmt::Debug> std::fmt::Debug for Shared<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.value.fmt(f)
    }
}

impl<T: ContentKey> ContentKey for Shared<T> {
    fn key(&self, h: &mut KeyHasher) {
        let mut k = self.key.load(Relaxed);
        if k == 0 {
            let mut own = KeyHasher::default();
            self.value.key(&mut own);
            k = own.finish().max(1);
            self.key.store(k, Relaxed);
        }
        h.write_u64(k);
    }
}

/// Maps and sets of the passes' lookups hash with [`KeyHasher`]: their keys are short
/// ids and IRIs, not adversarial input, and SipHash cost more than the lookups.
pub type FastHash = std::hash::BuildHasherDefault<KeyHasher>;

/// A map hashed with [`FastHash`].
pub type FastMap<K, V> = std::collections::HashMap<K, V, FastHash>;

/// A set hashed with [`FastHash`].
pub type FastSet<K> = std::collections::HashSet<K, FastHash>;

/// A text's 64-bit key: indexes keyed by it hold no copies of the ids and IRIs they
/// index (copying them was most of building and forking those indexes).
pub fn text_key(s: &str) -> u64 {
    let mut h = KeyHasher::default();
    h.write(s.as_bytes());
    h.finish()
}

/// What enters a graph's key.
pub trait ContentKey {
    /// Feeds the value into `h`.
    fn key(&self, h: &mut KeyHasher);
}

macro_rules! key_by_hash {
    ($($t:ty),*) => {$(
        impl $crate::context::hashing::ContentKey for $t {
            fn key(&self, h: &mut $crate::context::hashing::KeyHasher) {
                std::hash::Hash::hash(self, h);
            }
        }
    )*};
}
pub(super) use key_by_hash;

key_by_hash!(str, String, bool, u32, usize);

impl ContentKey for f64 {
    fn key(&self, h: &mut KeyHasher) {
        h.write_u64(self.to_bits());
    }
}

impl<T: ContentKey> ContentKey for Option<T> {
    fn key(&self, h: &mut KeyHasher) {
        match self {
            None => h.write_u8(0),
            Some(v) => {
                h.write_u8(1);
                v.key(h);
            }
        }
    }
}

impl<T: ContentKey> ContentKey for [T] {
    fn key(&self, h: &mut KeyHasher) {
        h.write_usize(self.len());
        for v in self {
            v.key(h);
        }
    }
}

impl<T: ContentKey> ContentKey for Vec<T> {
    fn key(&self, h: &mut KeyHasher) {
        self.as_slice().key(h);
    }
}

impl<T: ContentKey, const N: usize> ContentKey for [T; N] {
    fn key(&self, h: &mut KeyHasher) {
        self.as_slice().key(h);
    }
}

impl<A: ContentKey, B: ContentKey> ContentKey for (A, B) {
    fn key(&self, h: &mut KeyHasher) {
        self.0.key(h);
        self.1.key(h);
    }
}

impl<K: ContentKey, V: ContentKey> ContentKey for std::collections::BTreeMap<K, V> {
    fn key(&self, h: &mut KeyHasher) {
        h.write_usize(self.len());
        for (k, v) in self {
            k.key(h);
            v.key(h);
        }
    }
}
