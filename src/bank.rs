//! The description-embedding bank (`partdex-bank/1`, docs/FORMATS.md, "Description bank").
//!
//! Token features of the category/task and part descriptions, computed offline by a frozen text
//! encoder, real tokens only. Keys `cat/{category}/{task}/{variant}` and
//! `part/{category}/{part_label}/{variant}` (lower-case). Lookups borrow from the bank and do not
//! allocate; the request's variant is `seed mod n_variants` ([`variant_for_seed`]).

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::LoadError;
use crate::tensor_file::{StoredDtype, TensorFile};

/// The format tag of bank files.
pub const BANK_FORMAT: &str = "partdex-bank/1";

/// What [`Bank::find_category`] did not find.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MissingText {
    /// No description of the category at all.
    Category,
    /// The category has descriptions, but none for the task.
    Task,
}

/// One description's token features: `tokens × dim` f32, row-major.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Embedding<'a> {
    /// Number of real tokens (≥ 1).
    pub tokens: usize,
    /// Feature width (the bank's `text_dim`).
    pub dim: usize,
    /// `tokens × dim` values.
    pub data: &'a [f32],
}

/// A lookup that found nothing. The fields name what was asked for.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[allow(clippy::enum_variant_names)] // the names say what was unknown
pub enum BankError {
    /// No description of this category at all.
    #[error("the description bank has no category `{}`", crate::escape::escaped(.0))]
    UnknownCategory(String),
    /// The category exists but not with this task.
    #[error(
        "the description bank has no task `{}` for category `{}`",
        crate::escape::escaped(task),
        crate::escape::escaped(category)
    )]
    UnknownTask {
        /// Category.
        category: String,
        /// Task.
        task: String,
    },
    /// The category exists but not this part label.
    #[error(
        "the description bank has no part `{}` for category `{}`",
        crate::escape::escaped(label),
        crate::escape::escaped(category)
    )]
    UnknownPart {
        /// Category.
        category: String,
        /// Part label.
        label: String,
    },
}

#[derive(Debug, Clone)]
struct Entry {
    tokens: usize,
    data: Vec<f32>,
}

type Table = BTreeMap<String, BTreeMap<String, Vec<Entry>>>;

/// A loaded bank.
#[derive(Debug, Clone)]
pub struct Bank {
    /// Text encoder that produced the features (metadata `text_encoder`).
    pub text_encoder: String,
    /// Feature width.
    pub text_dim: usize,
    cats: Table,
    parts: Table,
    texts: BTreeMap<String, String>,
    targets: Targets,
}

/// Category → task → target part labels.
type Targets = BTreeMap<String, BTreeMap<String, Vec<String>>>;

/// The metadata `targets` (empty when absent), parsed and checked: every target must be a task
/// the bank describes and name at least one part label it describes for that category.
fn load_targets(text: Option<&String>, cats: &Table, parts: &Table) -> Result<Targets, String> {
    let Some(text) = text else { return Ok(Targets::new()) };
    let targets: Targets = serde_json::from_str(text).map_err(|e| e.to_string())?;
    for (cat, tasks) in &targets {
        for (task, labels) in tasks {
            if !cats.get(cat).is_some_and(|t| t.contains_key(task)) {
                return Err(format!("names task `{task}` of `{cat}`, which has no description"));
            }
            if labels.is_empty() {
                return Err(format!("task `{task}` of `{cat}` lists no part"));
            }
            if let Some(l) =
                labels.iter().find(|l| !parts.get(cat).is_some_and(|p| p.contains_key(*l)))
            {
                return Err(format!(
                    "task `{task}` of `{cat}` names part `{l}`, which has no description"
                ));
            }
        }
    }
    Ok(targets)
}

/// The variant a request uses: `seed mod n_variants` (0 when `n_variants` is 0).
pub fn variant_for_seed(seed: u64, n_variants: usize) -> usize {
    if n_variants == 0 {
        0
    } else {
        (seed % n_variants as u64) as usize
    }
}

impl Bank {
    /// Load and validate a bank file: format tag, `text_dim` (1..=
    /// [`crate::config::bounds::MAX_TEXT_DIM`]), every key well-formed and
    /// lower-case, every tensor `[T ≥ 1, text_dim]` of f16/bf16/f32 with finite values, variants
    /// of each description numbered 0..n without gaps.
    pub fn load(path: &Path) -> Result<Self, LoadError> {
        let f = TensorFile::open(path)?;
        let pb = || path.to_path_buf();
        let meta_err =
            |key: &str, reason: String| LoadError::Metadata { path: pb(), key: key.into(), reason };
        let format = f.meta("format")?;
        if format != BANK_FORMAT {
            return Err(meta_err("format", format!("is {format:?}, expected {BANK_FORMAT:?}")));
        }
        let text_dim: usize = f
            .meta("text_dim")?
            .parse()
            .map_err(|_| meta_err("text_dim", "not an integer".into()))?;
        let max_dim = crate::config::bounds::MAX_TEXT_DIM;
        if !(1..=max_dim).contains(&text_dim) {
            return Err(meta_err("text_dim", format!("{text_dim} is outside 1..={max_dim}")));
        }
        let texts: BTreeMap<String, String> = match f.metadata.get("texts") {
            Some(t) => serde_json::from_str(t).map_err(|e| meta_err("texts", e.to_string()))?,
            None => BTreeMap::new(),
        };
        let mut staged: BTreeMap<(bool, String, String), BTreeMap<usize, Entry>> = BTreeMap::new();
        for (name, e) in &f.tensors {
            let bad =
                |reason: String| LoadError::BadValues { path: pb(), name: name.clone(), reason };
            let parts: Vec<&str> = name.split('/').collect();
            let (is_cat, cat, sub, var) = match parts.as_slice() {
                ["cat", c, t, v] => (true, *c, *t, *v),
                ["part", c, l, v] => (false, *c, *l, *v),
                _ => return Err(bad("key is not cat/{category}/{task}/{variant} or part/{category}/{label}/{variant}".into())),
            };
            if name.to_lowercase() != *name || cat.is_empty() || sub.is_empty() {
                return Err(bad("keys must be lower-case and non-empty".into()));
            }
            let var: usize = var.parse().map_err(|_| bad("variant is not a number".into()))?;
            if !matches!(e.dtype, StoredDtype::F16 | StoredDtype::BF16 | StoredDtype::F32) {
                return Err(LoadError::Dtype {
                    path: pb(),
                    name: name.clone(),
                    found: e.dtype.name().into(),
                    expected: "f16, bf16 or f32".into(),
                });
            }
            if e.shape.len() != 2 || e.shape[0] == 0 || e.shape[1] != text_dim {
                return Err(LoadError::Shape {
                    path: pb(),
                    name: name.clone(),
                    found: e.shape.clone(),
                    expected: vec![e.shape.first().copied().unwrap_or(1).max(1), text_dim],
                });
            }
            let data = f.f32(name, None)?;
            if let Some(i) = data.iter().position(|v| !v.is_finite()) {
                return Err(bad(format!("element {i} is {}", data[i])));
            }
            staged
                .entry((is_cat, cat.to_string(), sub.to_string()))
                .or_default()
                .insert(var, Entry { tokens: e.shape[0], data });
        }
        let (mut cats, mut parts) = (Table::new(), Table::new());
        for ((is_cat, cat, sub), vars) in staged {
            if vars.keys().enumerate().any(|(i, k)| i != *k) {
                let kind = if is_cat { "cat" } else { "part" };
                return Err(LoadError::BadValues {
                    path: pb(),
                    name: format!("{kind}/{cat}/{sub}"),
                    reason: "variants must be numbered 0..n without gaps".into(),
                });
            }
            let table = if is_cat { &mut cats } else { &mut parts };
            table.entry(cat).or_default().insert(sub, vars.into_values().collect());
        }
        let targets = load_targets(f.metadata.get("targets"), &cats, &parts)
            .map_err(|reason| meta_err("targets", reason))?;
        let text_encoder = f.meta("text_encoder")?.to_string();
        Ok(Self { text_encoder, text_dim, cats, parts, texts, targets })
    }

    /// The part labels the (category, task) calls for, from the metadata `targets`
    /// (docs/FORMATS.md, "Description bank"), in the file's order; empty when the bank names
    /// none (a bank written before the field existed). No allocation.
    pub fn task_targets(&self, category: &str, task: &str) -> &[String] {
        self.targets.get(category).and_then(|m| m.get(task)).map_or(&[], Vec::as_slice)
    }

    /// Number of variants of the (category, task) description (0 if absent).
    pub fn n_category_variants(&self, category: &str, task: &str) -> usize {
        self.cats.get(category).and_then(|m| m.get(task)).map_or(0, Vec::len)
    }

    /// Number of variants of the (category, part label) description (0 if absent).
    pub fn n_part_variants(&self, category: &str, label: &str) -> usize {
        self.parts.get(category).and_then(|m| m.get(label)).map_or(0, Vec::len)
    }

    /// Category/task description `variant mod n_variants`, or why there is none. No allocation
    /// on success.
    pub fn category(
        &self,
        category: &str,
        task: &str,
        variant: usize,
    ) -> Result<Embedding<'_>, BankError> {
        self.find_category(category, task, variant).map_err(|missing| match missing {
            MissingText::Category => BankError::UnknownCategory(category.into()),
            MissingText::Task => {
                BankError::UnknownTask { category: category.into(), task: task.into() }
            }
        })
    }

    /// Like [`Bank::category`], without allocating on either outcome (the engine's path).
    pub fn find_category(
        &self,
        category: &str,
        task: &str,
        variant: usize,
    ) -> Result<Embedding<'_>, MissingText> {
        let tasks = self.cats.get(category).ok_or(MissingText::Category)?;
        let vars = tasks.get(task).ok_or(MissingText::Task)?;
        Ok(self.embedding(&vars[variant % vars.len()]))
    }

    /// The category–task description a request of `seed` reads, and its variant index: the
    /// variant is chosen by the seed among the pair's descriptions ([`variant_for_seed`],
    /// docs/DETERMINISM.md), in one lookup. No allocation.
    pub fn task_text(
        &self,
        category: &str,
        task: &str,
        seed: u64,
    ) -> Result<(Embedding<'_>, usize), MissingText> {
        let tasks = self.cats.get(category).ok_or(MissingText::Category)?;
        let vars = tasks.get(task).ok_or(MissingText::Task)?;
        let variant = variant_for_seed(seed, vars.len());
        Ok((self.embedding(&vars[variant % vars.len()]), variant))
    }

    /// The description of part `label` a request of `seed` reads (the variant chosen by the
    /// seed), if the bank has one. No allocation.
    pub fn part_text(&self, category: &str, label: &str, seed: u64) -> Option<Embedding<'_>> {
        let vars = self.parts.get(category)?.get(label)?;
        Some(self.embedding(&vars[variant_for_seed(seed, vars.len()) % vars.len()]))
    }

    /// Part description `variant mod n_variants`, if the bank has it. No allocation.
    pub fn find_part(&self, category: &str, label: &str, variant: usize) -> Option<Embedding<'_>> {
        let vars = self.parts.get(category)?.get(label)?;
        Some(self.embedding(&vars[variant % vars.len()]))
    }

    /// Like [`Bank::find_part`], with an error naming what is missing.
    pub fn part(
        &self,
        category: &str,
        label: &str,
        variant: usize,
    ) -> Result<Embedding<'_>, BankError> {
        if !self.cats.contains_key(category) && !self.parts.contains_key(category) {
            return Err(BankError::UnknownCategory(category.into()));
        }
        self.find_part(category, label, variant).ok_or_else(|| BankError::UnknownPart {
            category: category.into(),
            label: label.into(),
        })
    }

    /// Categories with at least one description, sorted.
    pub fn categories(&self) -> impl Iterator<Item = &str> {
        let mut all: Vec<&str> =
            self.cats.keys().chain(self.parts.keys()).map(String::as_str).collect();
        all.sort_unstable();
        all.dedup();
        all.into_iter()
    }

    /// Tasks of a category, sorted.
    pub fn tasks(&self, category: &str) -> impl Iterator<Item = &str> {
        self.cats.get(category).into_iter().flat_map(|m| m.keys().map(String::as_str))
    }

    /// Part labels of a category, sorted.
    pub fn part_labels(&self, category: &str) -> impl Iterator<Item = &str> {
        self.parts.get(category).into_iter().flat_map(|m| m.keys().map(String::as_str))
    }

    /// The source text of a key (`cat/mug/use/0`), if the file has it.
    pub fn text(&self, key: &str) -> Option<&str> {
        self.texts.get(key).map(String::as_str)
    }

    fn embedding<'a>(&self, e: &'a Entry) -> Embedding<'a> {
        Embedding { tokens: e.tokens, dim: self.text_dim, data: &e.data }
    }
}
