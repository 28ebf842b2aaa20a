//! Building the graph from Visual Genome's `relationships.json`, and the synonym
//! table that maps annotators' object names to categories.

use super::*;

impl KnowledgeGraph {
    /// Builds the graph from Visual Genome's `relationships.json`: a JSON array of
    /// images `{"image_id": .., "relationships": [{"predicate": "on", "subject":
    /// {"name": "mug"}, "object": {"names": ["table"]}}, ..]}`. Subject and object
    /// are named by `name`, or else the first of `names`; names map to categories
    /// through `synonyms`; predicates are compared lower-cased with spaces
    /// collapsed, and empty predicates are skipped. Counts per (pair, predicate),
    /// with [`KnowledgeGraph::mine`]'s edge rule. Other fields are ignored. The file
    /// is streamed image by image, so the full 2.3M-relationship file fits in memory.
    pub fn from_visual_genome(
        path: &Path,
        synonyms: &Synonyms,
        threshold: u32,
    ) -> Result<(KnowledgeGraph, MiningReport), GraphError> {
        let file = std::fs::File::open(path).map_err(|source| GraphError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let json_error = |source| GraphError::VisualGenome {
            path: path.to_path_buf(),
            source,
        };
        let mut deserializer = serde_json::Deserializer::from_reader(std::io::BufReader::new(file));
        let mut counter = RelationCounter::default();
        let mut images = 0usize;
        VisualGenomeImages {
            counter: &mut counter,
            synonyms,
            images: &mut images,
        }
        .deserialize(&mut deserializer)
        .map_err(json_error)?;
        deserializer.end().map_err(json_error)?;
        Ok(counter.finish(images, threshold))
    }
}

#[derive(Deserialize)]
pub(super) struct VgImage {
    #[serde(default)]
    pub(super) image_id: Option<u64>,
    pub(super) relationships: Vec<VgRelationship>,
}

#[derive(Deserialize)]
pub(super) struct VgRelationship {
    pub(super) predicate: String,
    pub(super) subject: VgObject,
    pub(super) object: VgObject,
}

#[derive(Deserialize)]
pub(super) struct VgObject {
    #[serde(default)]
    pub(super) name: Option<String>,
    #[serde(default)]
    pub(super) names: Vec<String>,
}

impl VgObject {
    pub(super) fn name(&self) -> Option<&str> {
        self.name
            .as_deref()
            .or(self.names.first().map(String::as_str))
    }
}

/// Streams the top-level array of images, counting as it goes.
pub(super) struct VisualGenomeImages<'a> {
    pub(super) counter: &'a mut RelationCounter,
    pub(super) synonyms: &'a Synonyms,
    pub(super) images: &'a mut usize,
}

impl<'de> DeserializeSeed<'de> for VisualGenomeImages<'_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, deserializer: D) -> Result<(), D::Error> {
        deserializer.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for VisualGenomeImages<'_> {
    type Value = ();

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a JSON array of Visual Genome images")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        while let Some(image) = seq.next_element::<VgImage>()? {
            *self.images += 1;
            for (number, relationship) in image.relationships.iter().enumerate() {
                let predicate = normalize_name(&relationship.predicate);
                if predicate.is_empty() {
                    continue;
                }
                let where_ = || {
                    let image = image.image_id.map_or_else(
                        || format!("#{} (no image_id)", *self.images),
                        |id| id.to_string(),
                    );
                    format!("image {image}, relationship #{number}")
                };
                let subject = vg_name(&relationship.subject, "subject", where_)?;
                let object = vg_name(&relationship.object, "object", where_)?;
                match (self.synonyms.lookup(subject), self.synonyms.lookup(object)) {
                    (Some(a), Some(b)) => self.counter.record(a, b, &predicate),
                    // Unmapped names are seen but never counted.
                    (a, b) => {
                        self.counter.seen += 1;
                        for (name, class) in [(subject, a), (object, b)] {
                            if class.is_none() {
                                *self
                                    .counter
                                    .unmapped
                                    .entry(normalize_name(name))
                                    .or_default() += 1;
                            }
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// The name of a relationship's subject or object, or an error saying where
/// (`where_`: which image and relationship) the name is missing.
pub(super) fn vg_name<'r, E: serde::de::Error>(
    object: &'r VgObject,
    role: &str,
    where_: impl Fn() -> String,
) -> Result<&'r str, E> {
    object.name().ok_or_else(|| {
        E::custom(format!(
            "{}: {role} has neither \"name\" nor \"names\"",
            where_()
        ))
    })
}

/// Lower case, `_`/`-` as spaces, runs of whitespace collapsed, trimmed.
pub(super) fn normalize_name(name: &str) -> String {
    name.to_lowercase()
        .split(|c: char| c.is_whitespace() || c == '_' || c == '-')
        .filter(|w| !w.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
}

/// Extra names for categories, beyond each category's own words, as Visual
/// Genome's annotators wrote them. Structural classes (couch, sofa, toilet, desk)
/// deliberately map to nothing: they are not graph nodes.
pub(super) const EXTRA_SYNONYMS: &[(&str, &str)] = &[
    ("plant", "HousePlant"),
    ("potted plant", "HousePlant"),
    ("houseplant", "HousePlant"),
    ("flower pot", "HousePlant"),
    ("knob", "StoveKnob"),
    ("basin", "Sink"),
    ("washbasin", "Sink"),
    ("table", "TableTop"),
    ("counter", "TableTop"),
    ("countertop", "TableTop"),
    ("counter top", "TableTop"),
    ("tabletop", "TableTop"),
    ("cupboard", "Cabinet"),
    ("cabinets", "Cabinet"),
    ("refrigerator", "Fridge"),
    ("knives", "Knife"),
    ("frying pan", "Pan"),
    ("skillet", "Pan"),
    ("coffee maker", "CoffeeMachine"),
    ("espresso machine", "CoffeeMachine"),
    ("stove", "StoveBurner"),
    ("stovetop", "StoveBurner"),
    ("stove top", "StoveBurner"),
    ("burner", "StoveBurner"),
    ("dish", "Plate"),
    ("cup", "Mug"),
    ("coffee cup", "Mug"),
    ("coffee mug", "Mug"),
    ("microwave oven", "Microwave"),
    ("tv", "Television"),
    ("television set", "Television"),
    ("tv screen", "Television"),
    ("chairs", "Chair"),
    ("carton", "Box"),
    ("cardboard box", "Box"),
    ("rag", "Cloth"),
    ("dishcloth", "Cloth"),
    ("keys", "KeyChain"),
    ("key", "KeyChain"),
    ("keychain", "KeyChain"),
    ("picture", "Painting"),
    ("poster", "Painting"),
    ("artwork", "Painting"),
    ("picture hanger", "PaintingHanger"),
    ("sculpture", "Statue"),
    ("figurine", "Statue"),
    ("phone", "CellPhone"),
    ("cellphone", "CellPhone"),
    ("cell phone", "CellPhone"),
    ("mobile phone", "CellPhone"),
    ("smartphone", "CellPhone"),
    ("switch", "LightSwitch"),
    ("lightswitch", "LightSwitch"),
    ("candles", "Candle"),
    ("table lamp", "Lamp"),
    ("books", "Book"),
    ("blind", "Blinds"),
    ("window blinds", "Blinds"),
    ("window shade", "Blinds"),
    ("laptop computer", "Laptop"),
    ("clock", "AlarmClock"),
    ("wristwatch", "Watch"),
    ("toilet roll", "ToiletPaper"),
    ("toilet tissue", "ToiletPaper"),
    ("shower curtain", "ShowerDoor"),
    ("shower screen", "ShowerDoor"),
    ("soap dispenser", "SoapBottle"),
    ("soap", "SoapBar"),
    ("bar of soap", "SoapBar"),
    ("towel rack", "TowelHolder"),
    ("towel bar", "TowelHolder"),
    ("towel ring", "TowelHolder"),
    ("bath towel", "Towel"),
];

/// Maps object names as annotators write them (`refrigerator`, `coffee mug`,
/// `Potted Plant`) to categories.
#[derive(Clone, Debug, PartialEq)]
pub struct Synonyms {
    /// Normalised name -> category.
    names: HashMap<String, Class>,
}

impl Default for Synonyms {
    /// Every category's own words (`coffee machine`, and `coffeemachine`) plus
    /// common names from the table below (`refrigerator` -> Fridge, `tv` ->
    /// Television, `table`/`counter` -> TableTop, `plant` -> HousePlant, ...).
    fn default() -> Synonyms {
        let mut synonyms = Synonyms::empty();
        for class in Class::categories() {
            let words = crate::wordvec::split_class_name(class.name());
            synonyms.names.insert(words.join(" "), class);
            synonyms.names.insert(words.concat(), class);
        }
        for (name, class_name) in EXTRA_SYNONYMS {
            // The table is static and a unit test checks every entry, so a bad entry
            // cannot slip through; skip rather than panic.
            if let Some(class) = Class::from_name(class_name).filter(|c| c.is_category()) {
                synonyms.names.insert(normalize_name(name), class);
            }
        }
        synonyms
    }
}

impl Synonyms {
    /// A table that maps nothing.
    pub fn empty() -> Synonyms {
        Synonyms {
            names: HashMap::new(),
        }
    }

    /// Adds or replaces a name; fails for a structural class (not a graph node).
    pub fn insert(&mut self, name: &str, class: Class) -> Result<(), GraphError> {
        if !class.is_category() {
            return Err(GraphError::NotACategory { class });
        }
        self.names.insert(normalize_name(name), class);
        Ok(())
    }

    /// The built-in table extended (and overridden) by a JSON file of
    /// `{"annotator's name": "Category", ..}`; [`Synonyms::extra_table_json`] writes
    /// the built-in extra names in that form. Errors name the file and the entry.
    pub fn load_json(path: &Path) -> Result<Synonyms, GraphError> {
        let text = std::fs::read_to_string(path).map_err(|source| GraphError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let origin = path.display().to_string();
        let table: std::collections::BTreeMap<String, String> = serde_json::from_str(&text)
            .map_err(|source| GraphError::Json {
                origin: origin.clone(),
                source,
            })?;
        let mut synonyms = Synonyms::default();
        for (name, class_name) in table {
            let class = Class::from_name(&class_name).ok_or_else(|| GraphError::UnknownClass {
                origin: format!("{origin} (entry '{name}')"),
                name: class_name.clone(),
            })?;
            synonyms.insert(&name, class)?;
        }
        Ok(synonyms)
    }

    /// The built-in names beyond each category's own words, as the JSON a
    /// `--synonyms` file holds (pretty, sorted by name).
    pub fn extra_table_json() -> String {
        let table: std::collections::BTreeMap<&str, &str> =
            EXTRA_SYNONYMS.iter().copied().collect();
        serde_json::to_string_pretty(&table).unwrap_or_default()
    }

    /// Number of names.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// True when no name maps.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The category a name means: the normalised name itself, else without a
    /// plural `s`/`es`, else (for several words) its last word, the head noun
    /// (`coffee table` -> `table`), with the same plural rule.
    pub fn lookup(&self, name: &str) -> Option<Class> {
        let name = normalize_name(name);
        self.lookup_singular(&name).or_else(|| {
            let (_, head) = name.rsplit_once(' ')?;
            self.lookup_singular(head)
        })
    }

    pub(super) fn lookup_singular(&self, name: &str) -> Option<Class> {
        let get = |n: &str| self.names.get(n).copied();
        get(name)
            .or_else(|| name.strip_suffix('s').and_then(get))
            .or_else(|| name.strip_suffix("es").and_then(get))
    }
}
