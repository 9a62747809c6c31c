//! One name table per fieldless enum. The names an enum has in files, logs
//! and flags are interfaces ("ptdpc", "master_to_shim", …); [`names!`]
//! writes everything that spells them from one table, so a file, a log line
//! and a flag can never spell a variant differently:
//!
//! - `ALL`, `NAMES`, `name()`, `from_name()` and `Display`, always;
//! - `serde`: `Serialize`/`Deserialize` as that plain string (the invoking
//!   crate needs `serde`; behind its own feature in a `no_std` core crate);
//! - `clap`: `clap::ValueEnum`, so a flag takes exactly those names.
//!
//! ```
//! #[derive(Debug, Clone, Copy, PartialEq, Eq)]
//! enum Mode { Off, On }
//! names::names!(Mode { Off => "off", On => "on" });
//!
//! assert_eq!(Mode::from_name("on"), Some(Mode::On));
//! assert_eq!(Mode::ALL.map(Mode::name), ["off", "on"]);
//! assert_eq!(format!("{:>4}|", Mode::Off), " off|");
//! assert_eq!(names::OneOf(Mode::NAMES).to_string(), "off or on");
//! ```
#![no_std]

/// Writes a name list for an error message: "a", "a or b", "a, b or c".
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OneOf(pub &'static [&'static str]);

impl core::fmt::Display for OneOf {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let n = self.0.len();
        for (i, name) in self.0.iter().enumerate() {
            match i {
                0 => {}
                _ if i + 1 == n => f.write_str(" or ")?,
                _ => f.write_str(", ")?,
            }
            f.write_str(name)?;
        }
        Ok(())
    }
}

/// The name table of a fieldless enum: `names!(Type { Variant => "name", … })`,
/// optionally followed by `, serde` and/or `, clap` (see the crate docs).
#[macro_export]
macro_rules! names {
    ($ty:ident { $($v:ident => $s:literal),+ $(,)? } $(, $extra:ident)* $(,)?) => {
        impl $ty {
            /// Every variant, in table order.
            pub const ALL: [$ty; [$($s),+].len()] = [$($ty::$v),+];
            /// Every variant's name, in table order.
            pub const NAMES: &'static [&'static str] = &[$($s),+];

            /// The name in files, logs and flags.
            pub const fn name(self) -> &'static str {
                match self {
                    $($ty::$v => $s,)+
                }
            }

            pub fn from_name(name: &str) -> ::core::option::Option<Self> {
                match name {
                    $($s => ::core::option::Option::Some($ty::$v),)+
                    _ => ::core::option::Option::None,
                }
            }
        }

        impl ::core::fmt::Display for $ty {
            fn fmt(&self, f: &mut ::core::fmt::Formatter<'_>) -> ::core::fmt::Result {
                f.pad(self.name())
            }
        }

        $($crate::names!(@ $extra $ty);)*
    };

    (@ serde $ty:ident) => {
        impl ::serde::Serialize for $ty {
            fn serialize<S: ::serde::Serializer>(
                &self,
                s: S,
            ) -> ::core::result::Result<S::Ok, S::Error> {
                s.serialize_str(self.name())
            }
        }

        impl<'de> ::serde::Deserialize<'de> for $ty {
            fn deserialize<D: ::serde::Deserializer<'de>>(
                d: D,
            ) -> ::core::result::Result<Self, D::Error> {
                struct Name;
                impl ::serde::de::Visitor<'_> for Name {
                    type Value = $ty;
                    fn expecting(&self, f: &mut ::core::fmt::Formatter<'_>) -> ::core::fmt::Result {
                        ::core::write!(f, "one of {}", $crate::OneOf(<$ty>::NAMES))
                    }
                    fn visit_str<E: ::serde::de::Error>(
                        self,
                        v: &str,
                    ) -> ::core::result::Result<$ty, E> {
                        <$ty>::from_name(v).ok_or_else(|| E::unknown_variant(v, <$ty>::NAMES))
                    }
                }
                d.deserialize_str(Name)
            }
        }
    };

    (@ clap $ty:ident) => {
        impl ::clap::ValueEnum for $ty {
            fn value_variants<'a>() -> &'a [Self] {
                &<$ty>::ALL
            }
            fn to_possible_value(&self) -> ::core::option::Option<::clap::builder::PossibleValue> {
                ::core::option::Option::Some(::clap::builder::PossibleValue::new(self.name()))
            }
        }
    };
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::string::ToString;

    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    enum Hop {
        MasterToShim,
        ShimToSlave,
    }
    names!(Hop { MasterToShim => "master_to_shim", ShimToSlave => "shim_to_slave" }, serde, clap);

    #[test]
    fn the_table_is_every_spelling() {
        assert_eq!(Hop::ALL, [Hop::MasterToShim, Hop::ShimToSlave]);
        assert_eq!(Hop::NAMES, ["master_to_shim", "shim_to_slave"]);
        for h in Hop::ALL {
            assert_eq!(Hop::from_name(h.name()), Some(h));
            assert_eq!(h.to_string(), h.name());
            let json = serde_json::to_string(&h).unwrap();
            assert_eq!(json, std::format!("\"{}\"", h.name()));
            assert_eq!(serde_json::from_str::<Hop>(&json).unwrap(), h);
            let v = serde_json::Value::String(h.name().into());
            assert_eq!(serde_json::from_value::<Hop>(v).unwrap(), h);
            assert_eq!(<Hop as clap::ValueEnum>::from_str(h.name(), false), Ok(h));
        }
        assert_eq!(Hop::from_name("master"), None);
        let e = serde_json::from_str::<Hop>("\"x\"")
            .unwrap_err()
            .to_string();
        // serde's own wording, as a derive gives it.
        assert!(
            e.starts_with("unknown variant `x`, expected `master_to_shim` or `shim_to_slave`"),
            "{e}"
        );
        assert_eq!(crate::OneOf(&["a"]).to_string(), "a");
        assert_eq!(crate::OneOf(&["a", "b", "c"]).to_string(), "a, b or c");
    }
}
