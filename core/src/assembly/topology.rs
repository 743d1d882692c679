//! What an assembler's pattern was built for, and the check that sets still have it.

use super::ElementSet;

/// What the assembler's pattern depends on, as integers: the number of sets, and per
/// set its length and per element its stencil's point count, node count and nodes.
pub(super) fn topology(sets: &[&dyn ElementSet]) -> Vec<usize> {
    let mut t = vec![sets.len()];
    for set in sets {
        t.push(set.len());
        for i in 0..set.len() {
            let s = set.stencil(i);
            t.extend([s.n_points(), s.nodes().len()]);
            t.extend_from_slice(s.nodes());
        }
    }
    t
}

/// Whether `sets` have the topology `t` (of [`topology`]), compared without building
/// theirs: every assembly checks it, and hashing it cost 8 % of the default run.
pub(super) fn same_topology(t: &[usize], sets: &[&dyn ElementSet]) -> bool {
    // Takes `v` off the front of `rest` if it is there.
    fn take(rest: &mut &[usize], v: &[usize]) -> bool {
        match rest.strip_prefix(v) {
            Some(r) => {
                *rest = r;
                true
            }
            None => false,
        }
    }
    let mut rest = t;
    if !take(&mut rest, &[sets.len()]) {
        return false;
    }
    for set in sets {
        if !take(&mut rest, &[set.len()]) {
            return false;
        }
        for i in 0..set.len() {
            let s = set.stencil(i);
            let nodes = s.nodes();
            if !(take(&mut rest, &[s.n_points(), nodes.len()]) && take(&mut rest, nodes)) {
                return false;
            }
        }
    }
    rest.is_empty()
}

/// A hash of a topology (FNV-1a over its integers), to name it in an error.
pub(super) fn fingerprint(topology: &[usize]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &v in topology {
        for b in (v as u64).to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}
