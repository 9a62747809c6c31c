//! A test backend that records whether anything asked for text, so the
//! no-font path can be checked even when this machine has a font.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters_backend::{BackendColor, BackendCoord, BackendTextStyle, DrawingErrorKind};

#[derive(Debug, Default)]
pub(crate) struct Probe {
    pub text_calls: usize,
    pub pixels: usize,
}

pub(crate) struct ProbeBackend<'a>(&'a mut Probe);

impl DrawingBackend for ProbeBackend<'_> {
    type ErrorType = std::io::Error;

    fn get_size(&self) -> (u32, u32) {
        (1200, 900)
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        Ok(())
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        Ok(())
    }
    fn draw_pixel(
        &mut self,
        _: BackendCoord,
        _: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.pixels += 1;
        Ok(())
    }
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        _: &str,
        _: &S,
        _: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.text_calls += 1;
        Ok(())
    }
    fn estimate_text_size<S: BackendTextStyle>(
        &self,
        _: &str,
        _: &S,
    ) -> Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        // `&self` here: fail loudly instead, which the draw call reports.
        Err(DrawingErrorKind::FontError(Box::new(
            std::io::Error::other("text size asked for"),
        )))
    }
}

pub(crate) fn draw_counting(
    f: impl FnOnce(&DrawingArea<ProbeBackend<'_>, Shift>) -> Result<(), String>,
) -> Probe {
    let mut probe = Probe::default();
    {
        let root = ProbeBackend(&mut probe).into_drawing_area();
        if let Err(e) = f(&root) {
            drop(root);
            probe.text_calls += 1_000_000;
            eprintln!("draw failed: {e}");
            return probe;
        }
    }
    probe
}
