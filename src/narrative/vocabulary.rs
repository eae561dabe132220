//! The ACDL vocabulary, generated from the ontology's labels: adding a labelled class to K
//! adds a word. Word classes follow the taxonomy (a label of a subclass of `np:Color` is
//! a colour adjective, of `np:Action` an event verb, of `np:PhysicalObject` a noun).

use crate::ontology::WorldOntology;

const NP: &str = "http://www.naivphys.org/ont/naivphys.owl#";

/// Grammatical role of a lexeme.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum WordClass {
    /// An object, agent, room or substance.
    Noun,
    /// Colour adjective.
    Color,
    /// Material adjective.
    Material,
    /// Size adjective.
    Size,
    /// Shape adjective.
    Shape,
    /// Tightness adjective.
    Tightness,
    /// A spatial relation used after "is" ("in", "left to").
    Preposition,
    /// An event verb ("observes", "looks at").
    EventVerb,
    /// "the", "a", "this", ...
    Determiner,
    /// "is", "are".
    Copula,
    /// "and".
    Conjunction,
    /// "g", "kg".
    MassUnit,
}

impl WordClass {
    /// Adjective classes.
    pub fn is_adjective(self) -> bool {
        matches!(
            self,
            WordClass::Color
                | WordClass::Material
                | WordClass::Size
                | WordClass::Shape
                | WordClass::Tightness
        )
    }

    /// Name used in messages and JSON.
    pub fn name(self) -> &'static str {
        match self {
            WordClass::Noun => "noun",
            WordClass::Color => "colour",
            WordClass::Material => "material",
            WordClass::Size => "size",
            WordClass::Shape => "shape",
            WordClass::Tightness => "tightness",
            WordClass::Preposition => "preposition",
            WordClass::EventVerb => "verb",
            WordClass::Determiner => "determiner",
            WordClass::Copula => "is",
            WordClass::Conjunction => "and",
            WordClass::MassUnit => "mass unit",
        }
    }
}

/// A word or multi-word phrase with its meaning.
#[derive(Clone, Debug, PartialEq)]
pub struct Lexeme {
    /// The lower-case words.
    pub words: Vec<String>,
    /// Its role.
    pub class: WordClass,
    /// The ontology entity it names (class or property IRI), if any.
    pub iri: Option<String>,
    /// Kilograms per unit, for mass units.
    pub kg_per_unit: Option<f64>,
}

/// All lexemes, looked up by longest match.
#[derive(Clone, Debug, Default)]
pub struct Vocabulary {
    lexemes: Vec<Lexeme>,
}

fn words_of(phrase: &str) -> Vec<String> {
    phrase.split_whitespace().map(str::to_lowercase).collect()
}

impl Vocabulary {
    /// The function words of ACDL plus every label of `k`.
    pub fn from_ontology(k: &WorldOntology) -> Vocabulary {
        let mut v = Vocabulary::default();
        for (w, c) in [
            ("the", WordClass::Determiner),
            ("a", WordClass::Determiner),
            ("an", WordClass::Determiner),
            ("this", WordClass::Determiner),
            ("that", WordClass::Determiner),
            ("is", WordClass::Copula),
            ("are", WordClass::Copula),
            ("and", WordClass::Conjunction),
        ] {
            v.push(w, c, None);
        }
        for (unit, kg) in [
            ("g", 1e-3),
            ("gram", 1e-3),
            ("grams", 1e-3),
            ("kg", 1.0),
            ("kilogram", 1.0),
            ("kilograms", 1.0),
        ] {
            v.lexemes.push(Lexeme {
                words: vec![unit.into()],
                class: WordClass::MassUnit,
                iri: None,
                kg_per_unit: Some(kg),
            });
        }
        let np = |n: &str| format!("{NP}{n}");
        let categories = [
            (np("Color"), WordClass::Color),
            (np("Material"), WordClass::Material),
            (np("Size"), WordClass::Size),
            (np("Shape"), WordClass::Shape),
            (np("Tightness"), WordClass::Tightness),
            (np("Event"), WordClass::EventVerb),
        ];
        for class in k.classes() {
            let role = categories
                .iter()
                .find(|(sup, _)| k.is_subclass_of(class, sup) && class != sup)
                .map(|(_, r)| *r)
                .unwrap_or(WordClass::Noun);
            for label in k.labels(class) {
                v.push(label, role, Some(class));
            }
        }
        for p in k.object_properties() {
            for label in k.labels(p) {
                v.push(label, WordClass::Preposition, Some(p));
            }
        }
        v
    }

    fn push(&mut self, phrase: &str, class: WordClass, iri: Option<&str>) {
        let words = words_of(phrase);
        if !words.is_empty()
            && !self
                .lexemes
                .iter()
                .any(|l| l.words == words && l.class == class)
        {
            self.lexemes.push(Lexeme {
                words,
                class,
                iri: iri.map(str::to_string),
                kg_per_unit: None,
            });
        }
    }

    /// The lexemes of class `class` whose words start `words`, longest first.
    pub fn matches<'a>(&'a self, words: &[&str], class: WordClass) -> Option<&'a Lexeme> {
        self.lexemes
            .iter()
            .filter(|l| {
                l.class == class
                    && l.words.len() <= words.len()
                    && l.words.iter().zip(words).all(|(a, b)| a == b)
            })
            .max_by_key(|l| l.words.len())
    }

    /// Whether any lexeme starts with `word`.
    pub fn knows(&self, word: &str) -> bool {
        self.lexemes
            .iter()
            .any(|l| l.words.iter().any(|w| w == word))
    }

    /// Up to three known words closest to `word` by edit distance (at most 2 edits or a third of its length).
    pub fn closest(&self, word: &str) -> Vec<String> {
        let limit = 2.max(word.chars().count() / 3);
        let mut all: Vec<(usize, &str)> = self
            .lexemes
            .iter()
            .flat_map(|l| l.words.iter())
            .map(|w| (edit_distance(word, w), w.as_str()))
            .filter(|(d, _)| *d <= limit)
            .collect();
        all.sort();
        all.dedup_by(|a, b| a.1 == b.1);
        all.into_iter()
            .take(3)
            .map(|(_, w)| w.to_string())
            .collect()
    }

    /// Every lexeme.
    pub fn lexemes(&self) -> &[Lexeme] {
        &self.lexemes
    }
}

/// Levenshtein distance over characters.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for j in 0..b.len() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != b[j]))
                .min(row[j] + 1)
                .min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}
