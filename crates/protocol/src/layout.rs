//! Machine-readable layout of every sample: the field tables and what is
//! built from one (a markdown table, a JSON Schema).
//!
//! The [`wire_struct!`] macro declares a sample and its field table in one place,
//! so a field cannot exist on the wire without a row in `LAYOUT.md`
//! (written by [`crate::layout_doc`] from these tables).

use core::fmt::Write as _;

/// One payload field as a foreign (C++/Python) reader needs to see it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldDoc {
    pub name: &'static str,
    /// Rust type name (`u64`, `f64`, `u32`); all little-endian on our targets.
    pub ty: &'static str,
    pub offset: usize,
    pub size: usize,
    pub unit: &'static str,
    pub doc: &'static str,
}

/// Implemented by every sample type: its versioned iceoryx2 type name and fields.
pub trait WireLayout {
    /// The iceoryx2 type name; a layout change must bump its `::vN` suffix.
    const TYPE_NAME: &'static str;
    const SIZE: usize;
    const ALIGN: usize;
    const FIELDS: &'static [FieldDoc];
}

/// Declares a `#[repr(C)]`, `Copy`, `ZeroCopySend` sample, its [`WireLayout`]
/// table, and a compile-time proof that it has no implicit padding.
macro_rules! wire_struct {
    (
        $(#[doc = $sdoc:literal])*
        type_name = $tn:literal;
        pub struct $name:ident {
            $( $(#[doc = $doc:literal])+ $field:ident : $ty:ident [$unit:literal] ),+ $(,)?
        }
    ) => {
        $(#[doc = $sdoc])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, serde::Serialize, serde::Deserialize)]
        #[type_name($tn)]
        pub struct $name {
            $( $(#[doc = $doc])+ pub $field: $ty, )+
        }

        impl $crate::layout::WireLayout for $name {
            const TYPE_NAME: &'static str = $tn;
            const SIZE: usize = core::mem::size_of::<$name>();
            const ALIGN: usize = core::mem::align_of::<$name>();
            const FIELDS: &'static [$crate::layout::FieldDoc] = &[
                $( $crate::layout::FieldDoc {
                    name: stringify!($field),
                    ty: stringify!($ty),
                    offset: core::mem::offset_of!($name, $field),
                    size: core::mem::size_of::<$ty>(),
                    unit: $unit,
                    doc: concat!($($doc),+),
                }, )+
            ];
        }

        // Implicit padding would be uninitialised bytes in shared memory and a
        // layout a C reader could get wrong: the fields must tile the struct.
        const _: () = assert!(
            core::mem::size_of::<$name>() == 0 $( + core::mem::size_of::<$ty>() )+,
            concat!(stringify!($name), " has implicit padding")
        );
    };
}
pub(crate) use wire_struct;

/// Appends one markdown table for `T` to `out`.
pub fn write_table<T: WireLayout>(out: &mut String, rust_name: &str) {
    // Writing into a String cannot fail; ignore the fmt::Result.
    let _ = writeln!(
        out,
        "### `{rust_name}` — type name `{}`, {} bytes, align {}\n",
        T::TYPE_NAME,
        T::SIZE,
        T::ALIGN
    );
    let _ = writeln!(out, "| field | type | offset | size | unit | meaning |");
    let _ = writeln!(out, "|---|---|---:|---:|---|---|");
    for f in T::FIELDS {
        let _ = writeln!(
            out,
            "| `{}` | `{}` | {} | {} | {} | {} |",
            f.name,
            f.ty,
            f.offset,
            f.size,
            f.unit,
            f.doc.trim()
        );
    }
    out.push('\n');
}

/// A JSON Schema (draft 2020-12) of `T` as serialised by serde_json: one
/// property per field, integers for the integer fields, numbers for the
/// floats; the field docs and units as descriptions. For recordings (MCAP)
/// that tools such as Foxglove open and plot without plugins.
pub fn json_schema<T: WireLayout>() -> serde_json::Value {
    let props: serde_json::Map<String, serde_json::Value> = T::FIELDS
        .iter()
        .map(|f| {
            let ty = if f.ty.starts_with('f') {
                "number"
            } else {
                "integer"
            };
            let desc = format!("{} [{}]", f.doc.trim(), f.unit);
            (
                f.name.to_string(),
                serde_json::json!({"type": ty, "description": desc}),
            )
        })
        .collect();
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": T::TYPE_NAME,
        "type": "object",
        "properties": props,
    })
}
