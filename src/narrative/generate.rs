//! Seeded random narratives for stress tests and benchmarks: everyday kitchen
//! statements drawn from a small vocabulary, some plausible, some not (a bowl in a
//! spoon), as a user typing for an hour would produce.

use rand_chacha::ChaCha8Rng;
use rand_core::{RngCore, SeedableRng};

const THINGS: [&str; 12] = [
    "spoon", "bowl", "mug", "cup", "plate", "bottle", "box", "fork", "knife", "milk", "table",
    "muesli",
];
const COLOURS: [&str; 4] = ["red", "green", "plastic", "blue"];
const RELATIONS: [&str; 7] = [
    "is in",
    "is on",
    "is left to",
    "is right to",
    "is behind",
    "is in front of",
    "is near",
];

fn pick<'a>(rng: &mut ChaCha8Rng, from: &[&'a str]) -> &'a str {
    from[(rng.next_u64() % from.len() as u64) as usize]
}

fn noun_phrase(rng: &mut ChaCha8Rng, sentence_start: bool) -> String {
    let article = if rng.next_u64().is_multiple_of(5) {
        "a"
    } else {
        "the"
    };
    let article = if sentence_start {
        let mut c = article.chars();
        c.next()
            .map(|f| f.to_ascii_uppercase())
            .into_iter()
            .chain(c)
            .collect()
    } else {
        article.to_string()
    };
    let colour = if rng.next_u64().is_multiple_of(4) {
        format!("{} ", pick(rng, &COLOURS))
    } else {
        String::new()
    };
    format!("{article} {colour}{}", pick(rng, &THINGS))
}

/// `statements` random statements (`seed` decides them) in `steps` time steps
/// (separated by lines `---`, as evenly as they divide).
pub fn random_narrative(seed: u64, statements: usize, steps: usize) -> String {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let steps = steps.clamp(1, statements.max(1));
    let mut out = String::new();
    for i in 0..statements {
        if i > 0 && i * steps / statements != (i - 1) * steps / statements {
            out.push_str("\n---\n");
        }
        let subject = noun_phrase(&mut rng, true);
        let relation = pick(&mut rng, &RELATIONS);
        let object = noun_phrase(&mut rng, false);
        out.push_str(&format!("{subject} {relation} {object}. "));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_gives_the_same_narrative_in_the_steps_asked() {
        let a = random_narrative(3, 20, 4);
        assert_eq!(a, random_narrative(3, 20, 4));
        assert_ne!(a, random_narrative(4, 20, 4));
        assert_eq!(a.matches("\n---\n").count(), 3);
        assert_eq!(a.matches(". ").count(), 20);
    }
}
