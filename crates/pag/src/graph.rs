//! The checked graph: nodes resolved to objects, people and the 12 body parts.

use crate::body_part::BodyPart;

/// A validated part affordance graph. Built only by [`crate::validate`], so every edge endpoint
/// exists and every body part is in the vocabulary.
#[derive(Debug, Clone, PartialEq)]
pub struct Pag {
    /// Objects in "object states" order, each the virtual parent of its part nodes.
    pub objects: Vec<PagObject>,
    /// People in "human states" order, each the virtual parent of its body-part nodes.
    pub people: Vec<PagPerson>,
    /// The contact edges in file order (duplicates removed).
    pub edges: Vec<PartContactEdge>,
    /// The long video prompt.
    pub interaction: String,
}

/// An object's virtual parent node: name, motion flags and its part nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct PagObject {
    /// The object's name, as in the bundle.
    pub name: String,
    /// Whether the object translates as a whole.
    pub is_translational: bool,
    /// Whether the object rotates as a whole.
    pub is_rotational: bool,
    /// The description from "object states".
    pub description: String,
    /// Part names in the order the PAG lists them.
    pub parts: Vec<String>,
}

/// A person's virtual parent node.
#[derive(Debug, Clone, PartialEq)]
pub struct PagPerson {
    /// The person's name ("person 1").
    pub name: String,
    /// The description from "human states".
    pub description: String,
    /// Body parts listed as nodes for this person, in vocabulary order.
    pub body_parts: Vec<BodyPart>,
}

/// One object part: indices into [`Pag::objects`] and that object's `parts`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ObjectPartRef {
    /// Index of the object.
    pub object: usize,
    /// Index of the part within the object.
    pub part: usize,
}

/// One body part of one person.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BodyPartRef {
    /// Index into [`Pag::people`].
    pub person: usize,
    /// The part.
    pub part: BodyPart,
}

/// What an object part touches: a body part or a part of another object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ContactTarget {
    /// A person's body part.
    Body(BodyPartRef),
    /// A part of a different object (an iron's soleplate on an ironing board's panel).
    ObjectPart(ObjectPartRef),
}

/// A planned contact between an object part and a body part or another object's part.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PartContactEdge {
    /// The object-part end (for object–object edges, the first node as written).
    pub object_part: ObjectPartRef,
    /// The other end.
    pub other: ContactTarget,
    /// The parts touch throughout the interaction.
    pub is_continuous: bool,
    /// The parts keep still relative to each other while touching.
    pub is_rel_static: bool,
}

impl Pag {
    /// Index of the object with this exact name.
    pub fn object_index(&self, name: &str) -> Option<usize> {
        self.objects.iter().position(|o| o.name == name)
    }

    /// Index of the person with this exact name.
    pub fn person_index(&self, name: &str) -> Option<usize> {
        self.people.iter().position(|p| p.name == name)
    }

    /// The `"<object>, <part>"` name of an object part, for messages and output.
    pub fn object_part_name(&self, r: ObjectPartRef) -> String {
        let o = &self.objects[r.object];
        format!("{}, {}", o.name, o.parts[r.part])
    }

    /// The `"<person>, <part>"` name of a body part.
    pub fn body_part_name(&self, r: BodyPartRef) -> String {
        format!("{}, {}", self.people[r.person].name, r.part)
    }

    /// Edges that touch the given object (at either end).
    pub fn edges_of_object(&self, object: usize) -> impl Iterator<Item = &PartContactEdge> {
        self.edges.iter().filter(move |e| {
            e.object_part.object == object
                || matches!(e.other, ContactTarget::ObjectPart(o) if o.object == object)
        })
    }
}
