//! A RANSAC loop whose hypotheses are computed ahead, several at a time in parallel, and
//! consumed one by one in order.
//!
//! A RANSAC iteration draws a minimal sample, fits a model to it and judges the model against
//! the best so far; only the last step depends on earlier iterations (and on it, how many
//! iterations are needed). So the draws and fits of the next few iterations are made ahead:
//! the draws in order from a copy of the generator, the fits in parallel, and each fitted model
//! is then judged in order exactly as a sequential loop would. When the loop stops, the
//! caller's generator is advanced by the draws that were used, so it ends where the sequential
//! loop would have left it, and every later random choice is unchanged.
//!
//! # Pitfalls
//! - The fit must be a pure function of the sample; anything that depends on the best model so
//!   far belongs in the judging step.
//! - Draws made ahead and not used are discarded; `draw` must consume the generator the same
//!   way each time it is called (it is called again on the caller's generator to replay).

use std::collections::VecDeque;

use rand::Rng;
use rayon::prelude::*;

/// Iterations drawn and fitted ahead at once.
const AHEAD: usize = 8;

/// Runs iterations `1, 2, …` while the iteration count is below the limit that `judge`
/// returns (`first_limit` before the first). Iteration 1 fits without a sample (`None`: the
/// all-points fit many RANSACs start with); each later one fits a sample from `draw`.
pub fn run<R, S, T>(
    rng: &mut R,
    first_limit: usize,
    mut draw: impl FnMut(&mut R) -> S,
    fit: impl Fn(Option<&S>) -> T + Sync,
    mut judge: impl FnMut(usize, T) -> usize,
) where
    R: Rng + Clone,
    S: Send + Sync,
    T: Send,
{
    let mut ahead = rng.clone();
    let mut fitted: VecDeque<T> = VecDeque::new();
    let (mut limit, mut iteration, mut used_draws) = (first_limit, 0, 0);
    while iteration < limit {
        if fitted.is_empty() {
            let samples: Vec<Option<S>> = (iteration + 1..=limit.min(iteration + AHEAD))
                .map(|i| (i > 1).then(|| draw(&mut ahead)))
                .collect();
            fitted.extend(samples.par_iter().map(|s| fit(s.as_ref())).collect::<Vec<T>>());
        }
        let model = fitted.pop_front().expect("refilled above while iterations remain");
        iteration += 1;
        if iteration > 1 {
            used_draws += 1;
        }
        limit = judge(iteration, model);
    }
    for _ in 0..used_draws {
        draw(rng);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// The same loop written sequentially.
    fn sequential(rng: &mut ChaCha8Rng, stop_at: u32) -> Vec<(usize, Option<u32>)> {
        let mut seen = Vec::new();
        let (mut limit, mut iteration) = (50, 0);
        while iteration < limit {
            iteration += 1;
            let sample = (iteration > 1).then(|| rng.random_range(0..100u32));
            seen.push((iteration, sample));
            if sample.is_some_and(|s| s >= stop_at) {
                limit = (iteration + 3).min(50);
            }
        }
        seen
    }

    #[test]
    fn the_loop_judges_and_leaves_the_generator_as_a_sequential_loop_does() {
        for (seed, stop_at) in [(1, 95), (2, 60), (3, 101), (4, 0)] {
            let mut a = ChaCha8Rng::seed_from_u64(seed);
            let expected = sequential(&mut a, stop_at);
            let mut b = ChaCha8Rng::seed_from_u64(seed);
            let (mut seen, mut limit) = (Vec::new(), 50);
            run(
                &mut b,
                50,
                |r: &mut ChaCha8Rng| r.random_range(0..100u32),
                |s: Option<&u32>| s.copied(),
                |iteration, sample| {
                    seen.push((iteration, sample));
                    if sample.is_some_and(|s| s >= stop_at) {
                        limit = (iteration + 3).min(50);
                    }
                    limit
                },
            );
            assert_eq!(seen, expected, "seed {seed}");
            assert_eq!(
                a.random::<u64>(),
                b.random::<u64>(),
                "seed {seed}: generators differ after the loop"
            );
        }
    }
}
