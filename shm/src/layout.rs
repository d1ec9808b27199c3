//! Machine-readable layout of every message: field names, offsets, sizes and element kinds.
//!
//! The description is what other languages check their mirrors against (see
//! `shm/python/softcatch_msgs.py`): a mirror that reads the same bytes must agree on every
//! line of [`describe`]. The field lists are checked at compile time to cover each struct
//! exactly, without padding, so a field added to a struct but not to its list does not compile.

use core::fmt;

use crate::{
    ControllerLog, Header, HostStatus, Message, ObjectObservation, ReleaseTrigger, WrenchSample,
};

/// The element type of a field on the wire. Every message is built from these alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `u32` scalar (`count == 1`) or array.
    U32(usize),
    /// `u64` scalar or array.
    U64(usize),
    /// `f64` (IEEE 754 binary64) scalar or array.
    F64(usize),
    /// The common [`Header`].
    Header,
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (name, count) = match *self {
            Kind::U32(n) => ("u32", n),
            Kind::U64(n) => ("u64", n),
            Kind::F64(n) => ("f64", n),
            Kind::Header => return f.write_str("Header"),
        };
        if count == 1 {
            f.write_str(name)
        } else {
            write!(f, "{name}[{count}]")
        }
    }
}

/// A type that may appear as a field of a message, with its wire kind.
pub trait Wire {
    /// The kind written in layout descriptions.
    const KIND: Kind;
}

impl Wire for u32 {
    const KIND: Kind = Kind::U32(1);
}
impl Wire for u64 {
    const KIND: Kind = Kind::U64(1);
}
impl Wire for f64 {
    const KIND: Kind = Kind::F64(1);
}
impl<const N: usize> Wire for [u32; N] {
    const KIND: Kind = Kind::U32(N);
}
impl<const N: usize> Wire for [f64; N] {
    const KIND: Kind = Kind::F64(N);
}
impl Wire for Header {
    const KIND: Kind = Kind::Header;
}

/// One field of a `#[repr(C)]` struct.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// Field name, as in Rust and in every mirror.
    pub name: &'static str,
    /// Byte offset from the start of the struct.
    pub offset: usize,
    /// Size in bytes.
    pub size: usize,
    /// Element kind.
    pub kind: Kind,
}

/// A named `u32` value carried in a field: an enum discriminant or a flag bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Constant {
    /// Name, `ENUM_VARIANT` or `FLAG`, as in every mirror.
    pub name: &'static str,
    /// Value on the wire.
    pub value: u32,
}

/// A struct whose layout is described field by field.
pub trait Layout: Sized {
    /// The Rust struct name (also the class name in mirrors).
    const STRUCT_NAME: &'static str;
    /// Every field in declaration order.
    const FIELDS: &'static [Field];
    /// The named values of its enum and flag fields.
    const CONSTANTS: &'static [Constant];
}

/// `true` if `fields` follow each other without gaps and end exactly at `size`: the struct has
/// no padding bytes (whose contents would be undefined on the wire) and no undescribed field.
pub const fn covers_without_padding(fields: &[Field], size: usize) -> bool {
    let mut end = 0;
    let mut i = 0;
    while i < fields.len() {
        if fields[i].offset != end {
            return false;
        }
        end += fields[i].size;
        i += 1;
    }
    end == size
}

/// Implements [`Layout`] for a struct from its field list and named values, and checks at
/// compile time that each listed type is the field's type and that the list covers the struct
/// without padding.
macro_rules! impl_layout {
    (
        $s:ident { $($field:ident : $ty:ty),+ $(,)? }
        constants { $($cname:ident = $cval:expr),* $(,)? }
    ) => {
        impl $crate::layout::Layout for $s {
            const STRUCT_NAME: &'static str = stringify!($s);
            const FIELDS: &'static [$crate::layout::Field] = &[$(
                $crate::layout::Field {
                    name: stringify!($field),
                    offset: core::mem::offset_of!($s, $field),
                    size: core::mem::size_of::<$ty>(),
                    kind: <$ty as $crate::layout::Wire>::KIND,
                },
            )+];
            const CONSTANTS: &'static [$crate::layout::Constant] = &[$(
                $crate::layout::Constant { name: stringify!($cname), value: $cval },
            )*];
        }
        const _: () = {
            #[allow(dead_code)]
            fn field_types_match(s: &$s) { $( let _: &$ty = &s.$field; )+ }
            assert!($crate::layout::covers_without_padding(
                <$s as $crate::layout::Layout>::FIELDS,
                core::mem::size_of::<$s>(),
            ));
        };
    };
}
pub(crate) use impl_layout;

/// Writes the description of one struct: a `type` line, a `field` line per field and a
/// `const` line per named value; `type_name` is `-` for the header, which is no message.
pub fn describe_struct<T: Layout>(out: &mut impl fmt::Write, type_name: &str) -> fmt::Result {
    let name = T::STRUCT_NAME;
    writeln!(
        out,
        "type {name} {type_name} {} {}",
        size_of::<T>(),
        align_of::<T>()
    )?;
    for f in T::FIELDS {
        writeln!(
            out,
            "field {name} {} {} {} {}",
            f.name, f.offset, f.size, f.kind
        )?;
    }
    for c in T::CONSTANTS {
        writeln!(out, "const {name} {} {}", c.name, c.value)?;
    }
    Ok(())
}

fn describe_message<T: Message>(out: &mut impl fmt::Write) -> fmt::Result {
    describe_struct::<T>(out, T::TYPE_NAME)
}

/// Writes the description of the header and every message, one fact per line:
///
/// ```text
/// type WrenchSample softcatch/WrenchSample/v1 72 8
/// field WrenchSample force 16 24 f64[3]
/// const WrenchSample STATUS_TARED 1
/// ```
///
/// The Python mirror prints the same lines from its `ctypes` structures and compares them.
pub fn describe(out: &mut impl fmt::Write) -> fmt::Result {
    describe_struct::<Header>(out, "-")?;
    describe_message::<WrenchSample>(out)?;
    describe_message::<ObjectObservation>(out)?;
    describe_message::<ReleaseTrigger>(out)?;
    describe_message::<ControllerLog>(out)?;
    describe_message::<HostStatus>(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::string::String;

    fn field(offset: usize, size: usize) -> Field {
        Field {
            name: "f",
            offset,
            size,
            kind: Kind::U32(1),
        }
    }

    #[test]
    fn padding_and_missing_fields_are_refused() {
        assert!(covers_without_padding(&[field(0, 8), field(8, 4)], 12));
        assert!(
            !covers_without_padding(&[field(0, 4), field(8, 8)], 16),
            "gap"
        );
        assert!(
            !covers_without_padding(&[field(0, 8)], 16),
            "tail not described"
        );
        assert!(
            !covers_without_padding(&[field(0, 8), field(4, 8)], 12),
            "overlap"
        );
    }

    #[test]
    fn kinds_print_as_mirrors_expect() {
        let mut s = String::new();
        use core::fmt::Write;
        write!(
            s,
            "{} {} {} {}",
            Kind::U32(1),
            Kind::F64(7),
            Kind::U64(2),
            Kind::Header
        )
        .unwrap();
        assert_eq!(s, "u32 f64[7] u64[2] Header");
    }

    fn type_name_is_versioned<T: Message>() -> String {
        let name = T::TYPE_NAME;
        let rest = name.strip_prefix("softcatch/").expect(name);
        let (ty, version) = rest.split_once("/v").expect(name);
        assert_eq!(ty, T::STRUCT_NAME, "{name} names another type");
        assert!(version.parse::<u32>().is_ok_and(|v| v >= 1), "{name}");
        name.into()
    }

    #[test]
    fn type_names_are_versioned_and_unique() {
        let mut names = std::vec![
            type_name_is_versioned::<WrenchSample>(),
            type_name_is_versioned::<ObjectObservation>(),
            type_name_is_versioned::<ReleaseTrigger>(),
            type_name_is_versioned::<ControllerLog>(),
            type_name_is_versioned::<HostStatus>(),
        ];
        names.sort();
        names.dedup();
        assert_eq!(names.len(), 5);
    }

    #[test]
    fn description_lists_every_field_with_offsets() {
        let mut s = String::new();
        describe(&mut s).unwrap();
        let lines: std::vec::Vec<&str> = s.lines().collect();
        assert_eq!(
            lines[..3],
            [
                "type Header - 16 8",
                "field Header stamp_ns 0 8 u64",
                "field Header sequence 8 8 u64"
            ]
        );
        for expected in [
            "type WrenchSample softcatch/WrenchSample/v1 72 8",
            "field WrenchSample header 0 16 Header",
            "field WrenchSample torque 40 24 f64[3]",
            "field WrenchSample device_status 68 4 u32",
            "const WrenchSample STATUS_GAP_BEFORE 8",
            "field ObjectObservation orientation 40 32 f64[4]",
            "const ObjectObservation SOURCE_PREDICTION 4",
            "field ControllerLog tau 232 56 f64[7]",
            "type HostStatus softcatch/HostStatus/v1 64 8",
        ] {
            assert!(lines.contains(&expected), "missing {expected:?} in\n{s}");
        }
        let fields = |t: &str| {
            lines
                .iter()
                .filter(|l| l.starts_with(&std::format!("field {t} ")))
                .count()
        };
        assert_eq!(fields("ControllerLog"), ControllerLog::FIELDS.len());
        assert_eq!(fields("ControllerLog"), 20);
    }
}
