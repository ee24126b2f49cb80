//! [`ActorIds`]: a set of remote actor ids, written `0-15` or `3,5,8-10`: the ids `llpm certs
//! --actors` issues certificates for, and the ids a learner's or router's access control binds
//! to those certificates (`[transport.zenoh] actor_ids`, `llpm router --actors`).

use std::fmt;
use std::str::FromStr;

/// Most ids one set may hold: each becomes a subject of zenoh's access control and a
/// certificate of `llpm certs`.
pub const MAX_ACTOR_IDS: usize = 4096;

/// The ids a learner or router admits when its table names none: `0-255`.
pub const DEFAULT_ACTOR_IDS: &str = "0-255";

/// A set of actor ids, kept as sorted, disjoint inclusive ranges.
///
/// # Examples
/// ```
/// use llpm_transport::net::ActorIds;
/// let ids: ActorIds = "8-10,3".parse()?;
/// assert_eq!(ids.iter().collect::<Vec<_>>(), [3, 8, 9, 10]);
/// assert!(ids.contains(9) && !ids.contains(4));
/// assert_eq!(ids.to_string(), "3,8-10");
/// assert!("5-2".parse::<ActorIds>().is_err());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ActorIds {
    ranges: Vec<(u32, u32)>,
}

/// Why a set of actor ids does not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("actor ids {text:?}: {reason} (expected ids and ranges such as \"0-15\" or \"3,5,8-10\")")]
pub struct ActorIdsError {
    /// The text as given.
    pub text: String,
    /// What is wrong with it.
    pub reason: String,
}

impl ActorIds {
    /// The set of the ids in `first..=last`.
    pub fn range(first: u32, last: u32) -> Self {
        Self {
            ranges: vec![(first.min(last), first.max(last))],
        }
    }

    /// Whether `id` is in the set.
    pub fn contains(&self, id: u32) -> bool {
        self.ranges.iter().any(|&(a, b)| (a..=b).contains(&id))
    }

    /// The ids, in increasing order.
    pub fn iter(&self) -> impl Iterator<Item = u32> + '_ {
        self.ranges.iter().flat_map(|&(a, b)| a..=b)
    }

    /// How many ids.
    pub fn len(&self) -> usize {
        self.ranges.iter().map(|&(a, b)| (b - a) as usize + 1).sum()
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.ranges.is_empty()
    }
}

impl Default for ActorIds {
    /// [`DEFAULT_ACTOR_IDS`].
    fn default() -> Self {
        DEFAULT_ACTOR_IDS.parse().expect("the default ids parse")
    }
}

impl FromStr for ActorIds {
    type Err = ActorIdsError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let bad = |reason: String| ActorIdsError {
            text: text.to_owned(),
            reason,
        };
        let id = |s: &str| {
            s.trim()
                .parse::<u32>()
                .map_err(|_| bad(format!("{s:?} is not an id 0 to {}", u32::MAX)))
        };
        let mut ranges = Vec::new();
        for part in text.split(',') {
            let (a, b) = match part.split_once('-') {
                Some((a, b)) => (id(a)?, id(b)?),
                None => {
                    let a = id(part)?;
                    (a, a)
                }
            };
            if a > b {
                return Err(bad(format!("range {part:?} runs backwards")));
            }
            ranges.push((a, b));
        }
        ranges.sort_unstable();
        let mut merged: Vec<(u32, u32)> = Vec::new();
        for (a, b) in ranges {
            match merged.last_mut() {
                Some(last) if u64::from(a) <= u64::from(last.1) + 1 => last.1 = last.1.max(b),
                _ => merged.push((a, b)),
            }
        }
        let ids = Self { ranges: merged };
        if ids.len() > MAX_ACTOR_IDS {
            return Err(bad(format!(
                "{} ids, at most {MAX_ACTOR_IDS} allowed",
                ids.len()
            )));
        }
        Ok(ids)
    }
}

impl fmt::Display for ActorIds {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, &(a, b)) in self.ranges.iter().enumerate() {
            if i > 0 {
                f.write_str(",")?;
            }
            if a == b {
                write!(f, "{a}")?;
            } else {
                write!(f, "{a}-{b}")?;
            }
        }
        Ok(())
    }
}

impl serde::Serialize for ActorIds {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for ActorIds {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_parse_merge_and_print_back() {
        let ids: ActorIds = " 4 , 0-2,3,10-12,11".parse().unwrap();
        assert_eq!(ids.to_string(), "0-4,10-12");
        assert_eq!(ids.len(), 8);
        assert_eq!(ActorIds::default().len(), 256);
        assert_eq!(ActorIds::range(7, 5).to_string(), "5-7");
        for bad in ["", "a", "1-", "-3", "5-2", "0-5000", "1,,2"] {
            let e = bad.parse::<ActorIds>().unwrap_err().to_string();
            assert!(e.contains(&format!("{bad:?}")), "{e}");
        }
        let json = serde_json::to_string(&ids).unwrap();
        assert_eq!(json, "\"0-4,10-12\"");
        assert_eq!(serde_json::from_str::<ActorIds>(&json).unwrap(), ids);
    }
}
