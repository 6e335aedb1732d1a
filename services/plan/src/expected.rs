//! Planning on the window distribution (issue 12, SPEC §7): the fitness of a
//! priority vector is the expected `R_net` of its decoded plan over `K`
//! sampled realisations of the Type-II windows (sample average
//! approximation).
//!
//! A priority vector is decoded once, on the planning task set (whatever
//! windows the caller chose, e.g. the steps likely to be active); the plan
//! it decodes to is then credited on each realisation exactly as the
//! evaluator credits a plan on the true windows: collection counts towards
//! the realised window that contains its slot, UAVs in id order within a
//! slot until the requirement is met, completion and quality rewards only
//! for completed windows. Every individual of every generation is scored
//! on the same realisations (common random numbers), so the optimizer
//! compares plans, not sampling noise. One decode is one decoder call; the
//! `K` credit evaluations per call are counted apart.

use crate::decoder::{Collection, Decoder, Scratch};
use crate::opt::Fitness;
use fortune_model::{PoiKind, Scenario};
use std::cell::RefCell;
use std::sync::atomic::{AtomicU64, Ordering};

/// `K` realisations of every Type-II PoI's windows, clipped to the
/// mission like planning tasks are.
#[derive(Clone, Debug, PartialEq)]
pub struct Realisations {
    /// `windows[s][poi]`: inclusive slot windows of PoI `poi` in sample `s`
    /// (empty for Type-I PoIs).
    windows: Vec<Vec<Vec<[u32; 2]>>>,
    /// Per PoI: data requirement and completion reward; `None` for Type I.
    poi: Vec<Option<(f64, f64)>>,
    delta_r: f64,
}

impl Realisations {
    /// `samples[s]` lists the windows of each Type-II PoI in sample `s` (a
    /// PoI not listed has no window in that sample).
    pub fn new(sc: &Scenario, samples: &[Vec<crate::PoiWindows>]) -> Self {
        let p = &sc.params;
        let last = p.slots.saturating_sub(1);
        let n = sc.pois.len();
        let windows = samples
            .iter()
            .map(|sample| {
                let mut per = vec![Vec::new(); n];
                for (id, ws) in sample {
                    let Some(slot) = per.get_mut(id.idx()) else {
                        continue;
                    };
                    if sc.pois[id.idx()].kind != PoiKind::TypeII {
                        continue;
                    }
                    slot.extend(ws.iter().filter_map(|&[s, e]| {
                        let (s, e) = (s.max(p.t0), e.min(last));
                        (s <= e).then_some([s, e])
                    }));
                }
                per
            })
            .collect();
        Self {
            windows,
            poi: sc
                .pois
                .iter()
                .map(|poi| (poi.kind == PoiKind::TypeII).then_some((poi.data_mbit, poi.reward)))
                .collect(),
            delta_r: p.delta_r,
        }
    }

    pub fn len(&self) -> usize {
        self.windows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.windows.is_empty()
    }

    /// Mean Type-II reward of `collections` (plus the fixed ones) over the
    /// realisations. `buf` is reused to sort the collecting UAV-slots.
    pub fn mean_credit(
        &self,
        collections: &[Collection],
        fixed: &[Collection],
        buf: &mut Vec<Slot>,
    ) -> f64 {
        if self.windows.is_empty() {
            return 0.0;
        }
        buf.clear();
        for c in collections.iter().chain(fixed) {
            for t in c.first..c.first + c.slots {
                buf.push(Slot {
                    poi: c.poi,
                    slot: t,
                    uav: c.uav,
                    rate: c.rate,
                    q: c.q,
                });
            }
        }
        // The evaluator's order: by PoI, then slot, then UAV id.
        buf.sort_by_key(|s| (s.poi, s.slot, s.uav));
        let mut total = 0.0;
        for sample in &self.windows {
            total += self.credit(sample, buf);
        }
        total / self.windows.len() as f64
    }

    /// Type-II reward of the sorted collecting slots on one realisation, in
    /// the evaluator's task order (PoI, then window).
    fn credit(&self, sample: &[Vec<[u32; 2]>], slots: &[Slot]) -> f64 {
        let mut reward = 0.0;
        let mut i = 0;
        while i < slots.len() {
            let poi = slots[i].poi;
            let j = i + slots[i..].partition_point(|s| s.poi == poi);
            let at = &slots[i..j];
            i = j;
            let (Some(Some((need, r))), Some(ws)) =
                (self.poi.get(poi as usize), sample.get(poi as usize))
            else {
                continue;
            };
            for &[s, e] in ws {
                let lo = at.partition_point(|x| x.slot < s);
                let (mut have, mut q) = (0.0, 0.0);
                for x in at[lo..].iter().take_while(|x| x.slot <= e) {
                    if have >= *need {
                        break;
                    }
                    have += x.rate;
                    q += x.q;
                }
                if have >= *need {
                    reward += r + self.delta_r * q;
                }
            }
        }
        reward
    }
}

/// One collecting UAV-slot at a Type-II PoI.
#[derive(Clone, Copy, Debug)]
pub struct Slot {
    poi: u32,
    slot: u32,
    uav: u32,
    rate: f64,
    q: f64,
}

/// Per-thread decoder and credit buffers of the fitness evaluations (the
/// expected fitness's and the `fortune` search's).
#[derive(Default)]
pub(crate) struct Buffers {
    pub(crate) scratch: Scratch,
    pub(crate) slots: Vec<Slot>,
}

thread_local! {
    pub(crate) static BUFFERS: RefCell<Buffers> = RefCell::new(Buffers::default());
}

/// The decoder's expected `R_net` over [`Realisations`]: the reward of
/// every task but the Type-II ones as decoded, the Type-II reward averaged
/// over the realisations (including `fixed` collections a re-plan keeps),
/// minus the plan's eco penalty.
pub struct ExpectedFitness<'a> {
    pub decoder: Decoder<'a>,
    pub realisations: &'a Realisations,
    /// Collections of kept visits (a re-plan's past and commitments).
    pub fixed: &'a [Collection],
    /// Credit evaluations done (calls × K).
    evaluations: AtomicU64,
}

impl<'a> ExpectedFitness<'a> {
    pub fn new(
        decoder: Decoder<'a>,
        realisations: &'a Realisations,
        fixed: &'a [Collection],
    ) -> Self {
        Self {
            decoder,
            realisations,
            fixed,
            evaluations: AtomicU64::new(0),
        }
    }

    /// Expected fitness of `priority` with caller-owned buffers.
    pub fn expected(&self, priority: &[f64], scratch: &mut Scratch, slots: &mut Vec<Slot>) -> f64 {
        self.decoder.decode_impl(priority, scratch, None);
        self.score_last(scratch, slots)
    }

    /// Expected fitness of the decode `scratch` holds (the last one run
    /// with it, whichever way it was run).
    pub fn score_last(&self, scratch: &Scratch, slots: &mut Vec<Slot>) -> f64 {
        self.evaluations
            .fetch_add(self.realisations.len() as u64, Ordering::Relaxed);
        let credit = self
            .realisations
            .mean_credit(&scratch.collections, self.fixed, slots);
        scratch.reward_not_ii + credit - scratch.eco
    }

    pub fn evaluations(&self) -> u64 {
        self.evaluations.load(Ordering::Relaxed)
    }
}

impl Fitness for ExpectedFitness<'_> {
    fn dim(&self) -> usize {
        self.decoder.problem.tasks.len()
    }
    fn fitness(&self, x: &[f64]) -> f64 {
        BUFFERS.with(|b| {
            let b = &mut *b.borrow_mut();
            self.expected(x, &mut b.scratch, &mut b.slots)
        })
    }
}
