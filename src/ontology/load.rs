//! Reading OWL 2 files with horned-owl: functional syntax (what SOMA and this project
//! use) and RDF/XML (the original NaivPhys4RP ontology, SOMA's USD.owl), following
//! `Import(...)` through an OASIS `catalog-v001.xml` beside the importing file or by file
//! name in a search path.

use horned_owl::model::{ArcStr, Build, Component};
use horned_owl::ontology::set::SetOntology;
use std::collections::{BTreeMap, HashSet};
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// An ontology file that could not be read, or an import that could not be found.
#[derive(Debug, thiserror::Error)]
#[error("{}: {what}", file.display())]
pub struct OntologyError {
    /// The file being read (for an import: the importing file).
    pub file: PathBuf,
    /// What went wrong.
    pub what: String,
}

/// One ontology document as read, with the IRIs it imports.
pub struct OntologyDocument {
    /// Where it was read from.
    pub path: PathBuf,
    /// The ontology IRI, if the document names one.
    pub iri: Option<String>,
    /// Its axioms and annotations.
    pub ontology: SetOntology<ArcStr>,
    /// IRIs of `Import(...)` components.
    pub imports: Vec<String>,
}

fn is_functional_syntax(text: &str) -> bool {
    let head = text.trim_start();
    head.starts_with("Prefix(") || head.starts_with("Ontology(")
}

/// Reads one file, functional syntax or RDF/XML (told apart by their first tokens).
pub fn read_document(
    path: &Path,
    build: &Build<ArcStr>,
) -> Result<OntologyDocument, OntologyError> {
    let text = std::fs::read_to_string(path).map_err(|e| OntologyError {
        file: path.to_path_buf(),
        what: format!("cannot read: {e}"),
    })?;
    read_document_text(path, &text, build)
}

/// Reads one document from its text; `path` names it in messages and in K.
pub fn read_document_text(
    path: &Path,
    text: &str,
    build: &Build<ArcStr>,
) -> Result<OntologyDocument, OntologyError> {
    let err = |what: String| OntologyError {
        file: path.to_path_buf(),
        what,
    };
    let ontology: SetOntology<ArcStr> = if is_functional_syntax(text) {
        let config = horned_owl::io::ParserConfiguration::new(build);
        horned_owl::io::ofn::reader::read(&mut BufReader::new(text.as_bytes()), config)
            .map_err(|e| err(format!("not valid OWL functional syntax: {e}")))?
            .0
    } else if text.trim_start().starts_with('<') {
        let config = horned_owl::io::RDFParserConfiguration::from(
            horned_owl::io::ParserConfiguration::new(build),
        );
        let (rdf, _incomplete): (
            horned_owl::io::rdf::reader::ConcreteRDFOntology<
                ArcStr,
                horned_owl::model::ArcAnnotatedComponent,
            >,
            _,
        ) = horned_owl::io::rdf::reader::read(&mut BufReader::new(text.as_bytes()), config)
            .map_err(|e| err(format!("not valid OWL RDF/XML: {e}")))?;
        rdf.into()
    } else {
        return Err(err("neither OWL functional syntax (starting with Prefix( or Ontology() nor RDF/XML (starting with <)".into()));
    };
    let mut iri = None;
    let mut imports = Vec::new();
    for ac in ontology.iter() {
        match &ac.component {
            Component::OntologyID(id) => iri = id.iri.as_ref().map(|i| i.to_string()),
            Component::Import(i) => imports.push(i.0.to_string()),
            _ => {}
        }
    }
    Ok(OntologyDocument {
        path: path.to_path_buf(),
        iri,
        ontology,
        imports,
    })
}

/// `name -> uri` entries of an OASIS XML catalog (as Protege writes them).
pub fn read_catalog(path: &Path) -> BTreeMap<String, String> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return BTreeMap::new();
    };
    let attr = |tag: &str, key: &str| {
        let pat = format!("{key}=\"");
        tag.find(&pat)
            .and_then(|s| tag[s + pat.len()..].split('"').next().map(str::to_string))
    };
    text.split("<uri ")
        .skip(1)
        .filter_map(|tag| {
            let tag = tag.split('>').next()?;
            Some((attr(tag, "name")?, attr(tag, "uri")?))
        })
        .collect()
}

/// Where the document for `iri`, imported from `importer`, lives.
fn resolve_import(iri: &str, importer: &Path, search_path: &[PathBuf]) -> Option<PathBuf> {
    let dir = importer.parent().unwrap_or(Path::new("."));
    if let Some(uri) = read_catalog(&dir.join("catalog-v001.xml")).get(iri) {
        let p = dir.join(uri);
        if p.exists() {
            return Some(p);
        }
    }
    let name = iri.trim_end_matches(['#', '/']).rsplit('/').next()?;
    std::iter::once(dir.to_path_buf())
        .chain(search_path.iter().cloned())
        .map(|d| d.join(name))
        .find(|p| p.exists())
}

/// Reads `path` and, depth first, every document it imports; each file once.
pub fn read_import_closure(
    path: &Path,
    search_path: &[PathBuf],
    build: &Build<ArcStr>,
) -> Result<Vec<OntologyDocument>, OntologyError> {
    let mut seen = HashSet::new();
    let mut out = Vec::new();
    let mut stack = vec![path.to_path_buf()];
    while let Some(p) = stack.pop() {
        let key = p.canonicalize().unwrap_or(p.clone());
        if !seen.insert(key) {
            continue;
        }
        let doc = read_document(&p, build)?;
        for iri in doc.imports.iter().rev() {
            let target = resolve_import(iri, &p, search_path).ok_or_else(|| OntologyError {
                file: p.clone(),
                what: format!(
                    "cannot find the import <{iri}>: it is neither in {} nor, by file name, in the search path; \
                     add its folder to the search path",
                    p.parent().unwrap_or(Path::new(".")).join("catalog-v001.xml").display()
                ),
            })?;
            stack.push(target);
        }
        out.push(doc);
    }
    Ok(out)
}
