//! What rmw_zenoh (the ROS 2 middleware on Zenoh) puts around a message, after its design
//! document (`docs/design.md` of ros2/rmw_zenoh): the key expression of a topic, the
//! liveliness tokens that make a node, a publisher and a subscription visible to `ros2 node
//! list` / `ros2 topic list`, the compact QoS string inside them, and the 33-byte attachment
//! of every message (sequence number, source timestamp, publisher GID).
//!
//! - topic key: `<domain_id>/<fully qualified name without its leading />/<type>/<hash>`;
//! - node token: `@ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/<enclave>/<namespace>/<node>`;
//! - entity token: `@ros2_lv/<domain>/<zid>/<nid>/<id>/MP|MS/<enclave>/<namespace>/<node>/
//!   <topic>/<type>/<hash>/<qos>`, names mangled (`/` → `%`, `/` alone → `%`);
//! - attachment: i64 sequence number, i64 source timestamp (ns since the epoch), both
//!   little-endian, then the GID as one length byte (16) and 16 bytes.

use sha2::{Digest, Sha256};

/// The hermetic key prefix of rmw_zenoh's liveliness tokens.
pub const ADMIN_SPACE: &str = "@ros2_lv";
/// Bytes of a GID.
pub const GID_BYTES: usize = 16;
/// Bytes of an attachment: 8 + 8 + 1 + 16.
pub const ATTACHMENT_BYTES: usize = 8 + 8 + 1 + GID_BYTES;
/// The type hash rmw_zenoh writes on distributions without type hashes (Humble).
pub const NO_TYPE_HASH: &str = "TypeHashNotSupported";

/// A message type as rmw_zenoh names it: the DDS name and the REP-2016 hash (RIHS01, as
/// `ros2 topic info -v` prints it; the same on Jazzy, Kilted and Rolling).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RosType {
    /// `package/msg/Name`, as users write it.
    pub ros: &'static str,
    /// `package::msg::dds_::Name_`, as it appears in keys.
    pub dds: &'static str,
    /// `RIHS01_<sha256 of the type description>`.
    pub hash: &'static str,
}

/// `nav_msgs/msg/Odometry`.
pub const ODOMETRY_TYPE: RosType = RosType {
    ros: "nav_msgs/msg/Odometry",
    dds: "nav_msgs::msg::dds_::Odometry_",
    hash: "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
};
/// `ackermann_msgs/msg/AckermannDriveStamped`.
pub const ACKERMANN_TYPE: RosType = RosType {
    ros: "ackermann_msgs/msg/AckermannDriveStamped",
    dds: "ackermann_msgs::msg::dds_::AckermannDriveStamped_",
    hash: "RIHS01_48ca7612a08d3bb72744fd98b71b7cf2ea24c6ad50fa4e1aa0bbad963c90d8cf",
};
/// `geometry_msgs/msg/Twist`.
pub const TWIST_TYPE: RosType = RosType {
    ros: "geometry_msgs/msg/Twist",
    dds: "geometry_msgs::msg::dds_::Twist_",
    hash: "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
};

/// `RELIABILITY`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reliability {
    /// Delivery retried until it succeeds (rmw_zenoh's default).
    Reliable,
    /// Data may be dropped.
    BestEffort,
}

/// `HISTORY`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum History {
    /// Keep the `depth` newest samples (rmw_zenoh's default).
    KeepLast,
    /// Keep all.
    KeepAll,
}

/// An entity's QoS as the car declares it: durability is always `VOLATILE` (a late command
/// is no command), deadline, lifespan and liveliness are rmw_zenoh's defaults.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QosConfig {
    /// `"reliable"` or `"best_effort"`.
    pub reliability: Reliability,
    /// `"keep_last"` or `"keep_all"`.
    pub history: History,
    /// Samples kept with `keep_last` (1 to 10 000).
    pub depth: u32,
}

impl Default for QosConfig {
    fn default() -> Self {
        Self {
            reliability: Reliability::Reliable,
            history: History::KeepLast,
            depth: 10,
        }
    }
}

/// rmw_zenoh's default depth: a QoS string leaves it out when equal.
const DEFAULT_DEPTH: u32 = 42;

impl QosConfig {
    /// The compact string of rmw_zenoh's `qos_to_keyexpr`: `reliability:durability:history,
    /// depth:deadline_s,ns:lifespan_s,ns:liveliness,lease_s,ns`, each component empty when it
    /// is rmw_zenoh's default (reliable, volatile, keep_last, 42, infinite, automatic), the
    /// others as the numbers of ROS 2's `rmw_qos_*_policy_e` enums.
    pub fn keyexpr(&self) -> String {
        let reliability = match self.reliability {
            Reliability::Reliable => "",
            Reliability::BestEffort => "2",
        };
        let history = match self.history {
            History::KeepLast => "",
            History::KeepAll => "2",
        };
        let depth = if self.depth == DEFAULT_DEPTH {
            String::new()
        } else {
            self.depth.to_string()
        };
        format!("{reliability}::{history},{depth}:,:,:,,")
    }
}

/// Replaces each `/` by `%`, as rmw_zenoh does for names inside a token.
pub fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// Checks a ROS name (a node name when `node`, else a topic or a namespace without its leading
/// `/`): tokens of letters, digits and `_`, none starting with a digit, separated by single
/// `/` (no `/` at all in a node name).
///
/// # Errors
/// What is wrong with it.
pub fn check_name(name: &str, node: bool) -> Result<(), String> {
    if name.is_empty() {
        return Err("is empty".into());
    }
    for token in name.split('/') {
        if node && token.len() != name.len() {
            return Err("holds a `/` (a node name is one token)".into());
        }
        let Some(first) = token.chars().next() else {
            return Err("has an empty token (`//`, or a `/` at the end)".into());
        };
        if first.is_ascii_digit() {
            return Err(format!("token {token:?} starts with a digit"));
        }
        if let Some(c) = token
            .chars()
            .find(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
        {
            return Err(format!("has {c:?} (only letters, digits, `_` and `/`)"));
        }
    }
    Ok(())
}

/// The fully qualified name of `topic` in `namespace` (`""` or `"/"`: none): an absolute
/// topic (`/odom`) stays, a relative one (`odom`) goes under the namespace.
///
/// # Errors
/// If the topic or the namespace is not a valid ROS name.
pub fn qualify(namespace: &str, topic: &str) -> Result<String, String> {
    let ns = namespace.trim_start_matches('/');
    if !ns.is_empty() {
        check_name(ns, false).map_err(|e| format!("namespace {namespace:?} {e}"))?;
    }
    let (absolute, rest) = match topic.strip_prefix('/') {
        Some(rest) => (true, rest),
        None => (false, topic),
    };
    check_name(rest, false).map_err(|e| format!("topic {topic:?} {e}"))?;
    Ok(if absolute || ns.is_empty() {
        format!("/{rest}")
    } else {
        format!("/{ns}/{rest}")
    })
}

/// The data key of topic `fq` (fully qualified) of type `ty` in `domain`; `hashes` false
/// writes [`NO_TYPE_HASH`] (Humble).
pub fn topic_key(domain: u32, fq: &str, ty: &RosType, hashes: bool) -> String {
    format!(
        "{domain}/{}/{}/{}",
        fq.trim_matches('/'),
        ty.dds,
        type_hash(ty, hashes)
    )
}

fn type_hash(ty: &RosType, hashes: bool) -> &'static str {
    if hashes {
        ty.hash
    } else {
        NO_TYPE_HASH
    }
}

/// The node a car's entities belong to, as rmw_zenoh names it in tokens.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeName {
    /// `ROS_DOMAIN_ID`.
    pub domain: u32,
    /// The Zenoh session's id (hex).
    pub zid: String,
    /// The node's id within the session.
    pub nid: u32,
    /// The namespace, `/` for none.
    pub namespace: String,
    /// The node name.
    pub name: String,
}

/// Publisher (`MP`) or subscription (`MS`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntityKind {
    /// A message publisher.
    Publisher,
    /// A message subscription.
    Subscription,
}

impl NodeName {
    /// The prefix every token of the node shares, up to `<id>`.
    fn head(&self, id: u32) -> String {
        format!(
            "{ADMIN_SPACE}/{}/{}/{}/{id}",
            self.domain, self.zid, self.nid
        )
    }

    /// `enclave/namespace/node` (enclave `/`, mangled).
    fn tail(&self) -> String {
        format!("%/{}/{}", mangle(&self.namespace), mangle(&self.name))
    }

    /// The node's liveliness token.
    pub fn node_token(&self) -> String {
        format!("{}/NN/{}", self.head(self.nid), self.tail())
    }

    /// The token of entity `id` of the node on topic `fq` (fully qualified) of type `ty`.
    pub fn entity_token(
        &self,
        id: u32,
        kind: EntityKind,
        fq: &str,
        ty: &RosType,
        hashes: bool,
        qos: &QosConfig,
    ) -> String {
        let kind = match kind {
            EntityKind::Publisher => "MP",
            EntityKind::Subscription => "MS",
        };
        format!(
            "{}/{kind}/{}/{}/{}/{}/{}",
            self.head(id),
            self.tail(),
            mangle(fq),
            mangle(ty.dds),
            type_hash(ty, hashes),
            qos.keyexpr()
        )
    }
}

/// A GID for the entity whose token is `token`: the first 16 bytes of its SHA-256 (rmw_zenoh
/// hashes the same key with XXH3-128; ROS tools only compare GIDs, so any stable 16 bytes do).
pub fn gid_of(token: &str) -> [u8; GID_BYTES] {
    let digest = Sha256::digest(token.as_bytes());
    let mut gid = [0u8; GID_BYTES];
    gid.copy_from_slice(&digest[..GID_BYTES]);
    gid
}

/// The attachment of one message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    /// The publisher's message counter.
    pub sequence_number: i64,
    /// When it was published, ns since the UNIX epoch.
    pub source_timestamp: i64,
    /// The publisher's GID.
    pub gid: [u8; GID_BYTES],
}

/// An attachment that is not rmw_zenoh's.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AttachmentError {
    /// No attachment (rmw_zenoh drops such a message too).
    #[error("no attachment (rmw_zenoh's sequence number, source timestamp and GID)")]
    Missing,
    /// Another size.
    #[error("attachment of {got} bytes, expected {ATTACHMENT_BYTES}")]
    Size {
        /// Bytes received.
        got: usize,
    },
    /// A GID length other than 16.
    #[error("attachment: source_gid length {got}, expected {GID_BYTES}")]
    GidLength {
        /// The length byte.
        got: u8,
    },
}

impl Attachment {
    /// The 33 bytes.
    pub fn to_bytes(&self) -> [u8; ATTACHMENT_BYTES] {
        let mut out = [0u8; ATTACHMENT_BYTES];
        out[..8].copy_from_slice(&self.sequence_number.to_le_bytes());
        out[8..16].copy_from_slice(&self.source_timestamp.to_le_bytes());
        out[16] = GID_BYTES as u8;
        out[17..].copy_from_slice(&self.gid);
        out
    }

    /// Decodes [`Self::to_bytes`].
    ///
    /// # Errors
    /// [`AttachmentError`] for another size or GID length.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, AttachmentError> {
        let bytes: &[u8; ATTACHMENT_BYTES] = bytes
            .try_into()
            .map_err(|_| AttachmentError::Size { got: bytes.len() })?;
        if usize::from(bytes[16]) != GID_BYTES {
            return Err(AttachmentError::GidLength { got: bytes[16] });
        }
        let mut seq = [0u8; 8];
        let mut stamp = [0u8; 8];
        let mut gid = [0u8; GID_BYTES];
        seq.copy_from_slice(&bytes[..8]);
        stamp.copy_from_slice(&bytes[8..16]);
        gid.copy_from_slice(&bytes[17..]);
        Ok(Self {
            sequence_number: i64::from_le_bytes(seq),
            source_timestamp: i64::from_le_bytes(stamp),
            gid,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_and_tokens_match_the_design_documents_examples() {
        // docs/design.md: `chatter` in domain 0, with and without a namespace.
        let string = RosType {
            ros: "std_msgs/msg/String",
            dds: "std_msgs::msg::dds_::String_",
            hash: "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
        };
        assert_eq!(
            topic_key(0, "/chatter", &string, true),
            "0/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        assert_eq!(
            topic_key(0, &qualify("/robot1", "chatter").unwrap(), &string, true),
            "0/robot1/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        let listener = NodeName {
            domain: 2,
            zid: "aac3178e146ba6f1fc6e6a4085e77f21".into(),
            nid: 0,
            namespace: "/".into(),
            name: "listener".into(),
        };
        assert_eq!(
            listener.node_token(),
            "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
        );
        let qos = QosConfig::default();
        assert_eq!(
            listener.entity_token(10, EntityKind::Subscription, "/chatter", &string, true, &qos),
            "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,10:,:,:,,"
        );
        // The talker's depth 7; best effort and keep_all are the enums' 2.
        let qos = QosConfig {
            depth: 7,
            ..QosConfig::default()
        };
        assert_eq!(qos.keyexpr(), "::,7:,:,:,,");
        let sensor = QosConfig {
            reliability: Reliability::BestEffort,
            history: History::KeepAll,
            depth: 42,
        };
        assert_eq!(sensor.keyexpr(), "2::2,:,:,:,,");
    }

    #[test]
    fn names_are_qualified_and_checked() {
        assert_eq!(qualify("", "odom").unwrap(), "/odom");
        assert_eq!(qualify("/", "odom").unwrap(), "/odom");
        assert_eq!(qualify("/car1", "odom").unwrap(), "/car1/odom");
        assert_eq!(qualify("car1", "/odom").unwrap(), "/odom");
        for bad in ["", "a//b", "odom/", "1odom", "od om", "a/*"] {
            assert!(qualify("", bad).is_err(), "{bad:?}");
        }
        assert!(check_name("llpm_car", true).is_ok());
        assert!(check_name("llpm/car", true).is_err());
    }

    #[test]
    fn attachments_round_trip_and_hostile_ones_are_refused() {
        let a = Attachment {
            sequence_number: 7,
            source_timestamp: 1_700_000_000_000_000_000,
            gid: gid_of("@ros2_lv/0/x/0/1/MP/%/%/n/%t/T/H/::,10:,:,:,,"),
        };
        let bytes = a.to_bytes();
        assert_eq!(&bytes[..8], &7i64.to_le_bytes());
        assert_eq!(bytes[16], 16);
        assert_eq!(Attachment::from_bytes(&bytes), Ok(a));
        assert_eq!(
            Attachment::from_bytes(&bytes[..32]),
            Err(AttachmentError::Size { got: 32 })
        );
        let mut bad = bytes;
        bad[16] = 17;
        assert_eq!(
            Attachment::from_bytes(&bad),
            Err(AttachmentError::GidLength { got: 17 })
        );
    }
}
