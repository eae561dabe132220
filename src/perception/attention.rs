//! The attention of the sensor model (the paper's section II.4): how much each pixel's
//! evidence counts when the data is fitted into an emulation. Where the narrative draws
//! attention ("the robot looks at the table"), it is full where it matters and
//! [`ATTENTION_FLOOR`] elsewhere: on what the robot looks at (the image region of the
//! support it looks at and the figure on it; the particles of an entity it looks at or
//! holds) and where the particles disagree (the first round's places of two different
//! entities cover the same pixel, so which of them is seen there is what the fit must
//! decide). The particles are the first round's distinct places of every target, their
//! silhouettes rendered by the hypothesis stage. A narrative that says nothing of
//! looking draws no attention: every pixel counts alike.

/// Weight of a pixel's evidence where attention is not drawn: it still counts (the
/// narrative may be incomplete), at half.
pub const ATTENTION_FLOOR: f32 = 0.5;

/// What the narrative's observing events say of one entity to find.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Attended {
    /// The narrative says nothing of looking.
    Unstated,
    /// The robot looks at it, or holds it while it looks.
    Looked,
    /// It rests on or in what the robot looks at.
    OnLooked,
    /// The robot looks elsewhere.
    Elsewhere,
}

/// One particle of the first round: the target it places, whether the robot looks at
/// that target, and the image pixels its silhouette covers.
#[derive(Clone, Debug)]
pub struct Particle {
    /// Index of its target.
    pub target: usize,
    /// Its target is [`Attended::Looked`].
    pub looked: bool,
    /// Its silhouette, full frame, row-major.
    pub covers: Vec<bool>,
}

/// Per pixel of an image of `pixels` pixels, the attention the fit weighs its evidence
/// by: 1 inside `looked_region` (the image region of a support the robot looks at),
/// where a looked-at particle covers it or particles of two targets do,
/// [`ATTENTION_FLOOR`] elsewhere.
pub fn attention_map(
    pixels: usize,
    looked_region: Option<&[bool]>,
    particles: &[Particle],
) -> Vec<f32> {
    let mut first_target: Vec<Option<usize>> = vec![None; pixels];
    let mut full: Vec<bool> = looked_region.map_or_else(|| vec![false; pixels], <[bool]>::to_vec);
    for p in particles {
        for (s, _) in p.covers.iter().enumerate().filter(|(_, c)| **c) {
            match first_target[s] {
                None => first_target[s] = Some(p.target),
                Some(t) if t != p.target => full[s] = true,
                Some(_) => {}
            }
            full[s] |= p.looked;
        }
    }
    full.into_iter()
        .map(|f| if f { 1.0 } else { ATTENTION_FLOOR })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn particle(target: usize, looked: bool, covered: &[usize]) -> Particle {
        let mut covers = vec![false; 8];
        for &s in covered {
            covers[s] = true;
        }
        Particle {
            target,
            looked,
            covers,
        }
    }

    #[test]
    fn attention_is_full_on_what_is_looked_at_and_where_two_entities_compete() {
        let particles = [
            particle(0, true, &[0, 1]),
            particle(1, false, &[3, 4]),
            // Another place of target 1: it disagrees with itself, not with another
            // entity.
            particle(1, false, &[4, 5]),
            particle(2, false, &[5, 6]),
        ];
        let f = ATTENTION_FLOOR;
        assert_eq!(
            attention_map(8, None, &particles),
            vec![1.0, 1.0, f, f, f, 1.0, f, f]
        );
        let table = [false, false, false, false, false, false, true, true];
        assert_eq!(
            attention_map(8, Some(&table), &particles),
            vec![1.0, 1.0, f, f, f, 1.0, 1.0, 1.0]
        );
    }

    #[test]
    fn without_particles_or_a_region_nothing_draws_attention() {
        assert_eq!(attention_map(3, None, &[]), vec![ATTENTION_FLOOR; 3]);
    }
}
