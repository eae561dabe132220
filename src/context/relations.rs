//! The relations of a scene graph, indexed by subject beside the list, so that the
//! rules that ask where an entity is placed or whether a triple holds cost a hash and a
//! few comparisons, not a scan of every relation (a long narrative has thousands).

use super::elements::{Predicate, Relation};
use super::hashing::{FastHash, Shared, text_key as subject_key};
use std::collections::HashMap;
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};
use std::sync::{Arc, OnceLock};

/// A graph's relations in the order they were added. Read as a slice; changed only
/// through these methods, which keep the index true. The index is built once a graph
/// has been asked more than [`SCANS_BEFORE_INDEX`] questions since it last changed in a
/// way the index cannot follow ([`Relations::retain`], [`Relations::iter_mut`], or a
/// change to an index shared with the graph it was cloned from): a graph asked a few
/// questions per step (a step of a long run) scans, one asked thousands (a long
/// narrative) looks up.
#[derive(Default)]
pub struct Relations {
    list: Vec<Shared<Relation>>,
    by_subject: OnceLock<Arc<ByEntity>>,
    scans: AtomicU32,
    /// The `in` relations by container (object), built on the first question about a
    /// container's contents and kept true as the subject index is.
    contents: OnceLock<Arc<ByEntity>>,
}

/// Questions answered by scanning the list before the index is built.
pub const SCANS_BEFORE_INDEX: u32 = 16;

impl Clone for Relations {
    fn clone(&self) -> Relations {
        Relations {
            list: self.list.clone(),
            by_subject: self.by_subject.clone(),
            scans: AtomicU32::new(self.scans.load(Relaxed)),
            contents: self.contents.clone(),
        }
    }
}

/// Relations by an entity they name (the subject index; the contents index by
/// container), in list order, under the entity's 64-bit hash (readers compare the id
/// too): building the index allocated and freed a copy of every subject's id, a tenth
/// of a long run.
type ByEntity = HashMap<u64, Vec<Shared<Relation>>, FastHash>;

/// Whether an index is built and another graph's copy holds it too.
fn shared(index: &OnceLock<Arc<ByEntity>>) -> bool {
    index.get().is_some_and(|ix| Arc::strong_count(ix) > 1)
}

impl Relations {
    /// Appends `r`.
    pub fn push(&mut self, r: Shared<Relation>) {
        if let Some(ix) = self.own_index() {
            ix.entry(subject_key(&r.subject))
                .or_default()
                .push(r.clone());
        }
        if r.predicate == Predicate::In
            && let Some(c) = self.own_contents()
        {
            c.entry(subject_key(&r.object)).or_default().push(r.clone());
        }
        self.list.push(r);
    }

    /// The contents index to change, as [`Relations::own_index`] (a shared one is
    /// dropped alone: the subject index may still be this graph's own).
    fn own_contents(&mut self) -> Option<&mut ByEntity> {
        if shared(&self.contents) {
            self.contents = OnceLock::new();
        }
        self.contents.get_mut().and_then(Arc::get_mut)
    }

    /// `r` taken out of the contents index, when it is there.
    fn forget_content(&mut self, r: &Relation) {
        if r.predicate != Predicate::In {
            return;
        }
        let key = subject_key(&r.object);
        if let Some(c) = self.own_contents()
            && let Some(own) = c.get_mut(&key)
        {
            own.retain(|x| !std::ptr::eq(x.as_ptr(), r));
            if own.is_empty() {
                c.remove(&key);
            }
        }
    }

    /// The index to change, when there is one not shared with another graph (a shared
    /// one is dropped: copying it would cost more than the scans before the next).
    fn own_index(&mut self) -> Option<&mut ByEntity> {
        if shared(&self.by_subject) {
            self.forget_index();
        }
        self.by_subject.get_mut().and_then(Arc::get_mut)
    }

    fn forget_index(&mut self) {
        self.by_subject = OnceLock::new();
        *self.scans.get_mut() = 0;
        self.contents = OnceLock::new();
    }

    /// Removes and returns the `i`-th relation.
    pub fn remove(&mut self, i: usize) -> Shared<Relation> {
        let r = self.list.remove(i);
        self.forget_content(&r);
        if let Some(ix) = self.own_index()
            && let Some(own) = ix.get_mut(&subject_key(&r.subject))
        {
            if let Some(k) = own.iter().position(|x| x.as_ptr() == r.as_ptr()) {
                own.remove(k);
            }
            if own.is_empty() {
                ix.remove(&subject_key(&r.subject));
            }
        }
        r
    }

    /// Removes the relations of the subjects `ids` that `gone` accepts, found through
    /// the index (the list is walked only when one goes).
    pub fn remove_of_subjects(&mut self, ids: &[&str], mut gone: impl FnMut(&Relation) -> bool) {
        let going: Vec<Shared<Relation>> = ids
            .iter()
            .flat_map(|id| self.of_subject(id))
            .filter(|r| gone(r))
            .cloned()
            .collect();
        if going.is_empty() {
            return;
        }
        for r in &going {
            self.forget_content(r);
        }
        // A set of addresses: a batch removes thousands from a list of tens of thousands.
        let doomed: std::collections::HashSet<*const Relation, FastHash> =
            going.iter().map(|r| r.as_ptr()).collect();
        if let Some(ix) = self.own_index() {
            for id in ids {
                let key = subject_key(id);
                if let Some(own) = ix.get_mut(&key) {
                    own.retain(|r| !doomed.contains(&r.as_ptr()));
                    if own.is_empty() {
                        ix.remove(&key);
                    }
                }
            }
        }
        if doomed.len() <= 4 {
            // A few: found by address and shifted out, cheaper than hashing every one.
            for p in &doomed {
                if let Some(i) = self.list.iter().position(|r| r.as_ptr() == *p) {
                    self.list.remove(i);
                }
            }
        } else {
            self.list.retain(|r| !doomed.contains(&r.as_ptr()));
        }
    }

    /// Keeps the relations `keep` accepts.
    pub fn retain(&mut self, keep: impl FnMut(&Shared<Relation>) -> bool) {
        self.list.retain(keep);
        self.forget_index();
    }

    /// The relations to change in place.
    pub fn iter_mut(&mut self) -> std::slice::IterMut<'_, Shared<Relation>> {
        self.forget_index();
        self.list.iter_mut()
    }

    /// The relations whose subject is `id`, in list order.
    pub fn of_subject<'a, 'b>(&'a self, id: &'b str) -> OfSubject<'a, 'b> {
        if self.by_subject.get().is_none() && self.scans.fetch_add(1, Relaxed) < SCANS_BEFORE_INDEX
        {
            return OfSubject::Scan(self.list.iter(), id);
        }
        OfSubject::Indexed(
            self.index()
                .get(&subject_key(id))
                .map(Vec::as_slice)
                .unwrap_or(&[])
                .iter(),
            id,
        )
    }

    /// The `in` relations whose container is `id`, in list order.
    pub fn contents_of<'a>(&'a self, id: &'a str) -> impl Iterator<Item = &'a Shared<Relation>> {
        let c = self.contents.get_or_init(|| {
            let mut c = ByEntity::default();
            for r in self.list.iter().filter(|r| r.predicate == Predicate::In) {
                c.entry(subject_key(&r.object)).or_default().push(r.clone());
            }
            Arc::new(c)
        });
        c.get(&subject_key(id))
            .map(Vec::as_slice)
            .unwrap_or(&[])
            .iter()
            .filter(move |r| r.object == id)
    }

    /// The first placement (`in` or `on`) of `id`.
    pub fn placement(&self, id: &str) -> Option<&Relation> {
        self.of_subject(id)
            .find(|r| r.predicate.is_placement())
            .map(|r| &**r)
    }

    /// Whether `subject predicate object` is among the relations.
    pub fn holds(&self, subject: &str, predicate: Predicate, object: &str) -> bool {
        self.of_subject(subject)
            .any(|r| r.predicate == predicate && r.object == object)
    }

    fn index(&self) -> &ByEntity {
        self.by_subject.get_or_init(|| {
            let mut ix = ByEntity::default();
            for r in &self.list {
                ix.entry(subject_key(&r.subject))
                    .or_default()
                    .push(r.clone());
            }
            Arc::new(ix)
        })
    }
}

/// The relations of one subject, in list order: from the index, or by a scan.
pub enum OfSubject<'a, 'b> {
    /// From the index (the subjects that share its hash compared).
    Indexed(std::slice::Iter<'a, Shared<Relation>>, &'b str),
    /// Scanning the list for the subject.
    Scan(std::slice::Iter<'a, Shared<Relation>>, &'b str),
}

impl<'a> Iterator for OfSubject<'a, '_> {
    type Item = &'a Shared<Relation>;
    fn next(&mut self) -> Option<&'a Shared<Relation>> {
        match self {
            OfSubject::Indexed(it, id) | OfSubject::Scan(it, id) => it.find(|r| r.subject == *id),
        }
    }
}

impl std::ops::Deref for Relations {
    type Target = [Shared<Relation>];
    fn deref(&self) -> &[Shared<Relation>] {
        &self.list
    }
}

impl<'a> IntoIterator for &'a Relations {
    type Item = &'a Shared<Relation>;
    type IntoIter = std::slice::Iter<'a, Shared<Relation>>;
    fn into_iter(self) -> Self::IntoIter {
        self.list.iter()
    }
}

impl From<Vec<Shared<Relation>>> for Relations {
    fn from(list: Vec<Shared<Relation>>) -> Relations {
        Relations {
            list,
            by_subject: OnceLock::new(),
            scans: AtomicU32::new(0),
            contents: OnceLock::new(),
        }
    }
}

impl std::fmt::Debug for Relations {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.list.fmt(f)
    }
}

impl PartialEq for Relations {
    fn eq(&self, other: &Relations) -> bool {
        self.list == other.list
    }
}
