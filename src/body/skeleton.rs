//! A named joint tree: names and parent indices, parents before children.

use super::BodyError;

/// Joint names with parent indices; `parents[i] < i` for every non-root joint.
#[derive(Debug, Clone, PartialEq)]
pub struct Skeleton {
    pub names: Vec<String>,
    pub parents: Vec<Option<usize>>,
}

impl Skeleton {
    /// Builds a skeleton, checking that every parent precedes its child.
    pub fn new(names: Vec<String>, parents: Vec<Option<usize>>) -> Result<Self, BodyError> {
        if names.len() != parents.len() {
            return Err(BodyError::Skeleton { reason: format!("{} names but {} parents", names.len(), parents.len()) });
        }
        for (i, p) in parents.iter().enumerate() {
            if let Some(p) = p {
                if *p >= i {
                    return Err(BodyError::Skeleton {
                        reason: format!("joint {} '{}' has parent {} that does not precede it", i, names[i], p),
                    });
                }
            }
        }
        Ok(Self { names, parents })
    }

    pub fn len(&self) -> usize {
        self.names.len()
    }

    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// Index of a joint by exact name.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// Index of a joint by name, or an error listing the valid names.
    pub fn require(&self, name: &str) -> Result<usize, BodyError> {
        self.index(name).ok_or_else(|| BodyError::UnknownJoint { name: name.to_string(), valid: self.names.join(", ") })
    }
}
