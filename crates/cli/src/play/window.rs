//! A plain desktop window (winit) that shows RGB frames (softbuffer: a CPU blit, no GL
//! context of its own — the pictures come from MuJoCo's offscreen renderer) and hands back
//! the keyboard and mouse events. The event loop is pumped from the caller's loop, so the
//! simulation, not the window system, sets the pace.
use anyhow::{anyhow, Result};
use std::collections::VecDeque;
use std::num::NonZeroU32;
use std::rc::Rc;
use std::time::Duration;
use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::platform::pump_events::{EventLoopExtPumpEvents, PumpStatus};
use winit::window::{Window, WindowAttributes, WindowId};

struct App {
    attrs: WindowAttributes,
    window: Option<Rc<Window>>,
    events: VecDeque<WindowEvent>,
    error: Option<String>,
}

impl ApplicationHandler for App {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.window.is_none() {
            match el.create_window(self.attrs.clone()) {
                Ok(w) => self.window = Some(Rc::new(w)),
                Err(e) => self.error = Some(e.to_string()),
            }
        }
    }

    fn window_event(&mut self, _el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        self.events.push_back(event);
    }
}

pub struct FrameWindow {
    event_loop: EventLoop<()>,
    app: App,
    window: Rc<Window>,
    surface: softbuffer::Surface<Rc<Window>, Rc<Window>>,
    _context: softbuffer::Context<Rc<Window>>,
    closed: bool,
}

impl FrameWindow {
    /// Opens a window of `width × height` pixels; fails with one line when there is no
    /// display to open it on.
    pub fn open(title: &str, width: u32, height: u32) -> Result<FrameWindow> {
        let display = std::env::var("DISPLAY")
            .or_else(|_| std::env::var("WAYLAND_DISPLAY"))
            .unwrap_or_default();
        let mut event_loop = EventLoop::new().map_err(|e| {
            anyhow!(
                "cannot open a window on display `{display}` ({e}); is a display running there?"
            )
        })?;
        let mut app = App {
            attrs: Window::default_attributes()
                .with_title(title)
                .with_inner_size(PhysicalSize::new(width, height)),
            window: None,
            events: VecDeque::new(),
            error: None,
        };
        // The window is created in the first `resumed`, a few pumps in.
        for _ in 0..200 {
            if app.window.is_some() || app.error.is_some() {
                break;
            }
            if let PumpStatus::Exit(code) =
                event_loop.pump_app_events(Some(Duration::from_millis(10)), &mut app)
            {
                return Err(anyhow!("the window system closed the event loop ({code})"));
            }
        }
        if let Some(e) = app.error.take() {
            return Err(anyhow!("cannot open a window: {e}"));
        }
        let window = app
            .window
            .clone()
            .ok_or_else(|| anyhow!("cannot open a window: the window system never made one"))?;
        let context = softbuffer::Context::new(window.clone())
            .map_err(|e| anyhow!("cannot draw into the window: {e}"))?;
        let surface = softbuffer::Surface::new(&context, window.clone())
            .map_err(|e| anyhow!("cannot draw into the window: {e}"))?;
        Ok(FrameWindow {
            event_loop,
            app,
            window,
            surface,
            _context: context,
            closed: false,
        })
    }

    /// The events since the last call (keys, mouse, resize, close).
    pub fn poll(&mut self) -> Vec<WindowEvent> {
        if let PumpStatus::Exit(_) = self
            .event_loop
            .pump_app_events(Some(Duration::ZERO), &mut self.app)
        {
            self.closed = true;
        }
        let events: Vec<WindowEvent> = self.app.events.drain(..).collect();
        if events
            .iter()
            .any(|e| matches!(e, WindowEvent::CloseRequested | WindowEvent::Destroyed))
        {
            self.closed = true;
        }
        events
    }

    pub fn closed(&self) -> bool {
        self.closed
    }

    /// The drawable size in pixels.
    pub fn size(&self) -> (u32, u32) {
        let s = self.window.inner_size();
        (s.width.max(1), s.height.max(1))
    }

    /// Shows an RGB frame (`w × h × 3`, rows from the top), scaled to the window
    /// (nearest pixel).
    pub fn show(&mut self, rgb: &[u8], w: usize, h: usize) -> Result<()> {
        let (ww, wh) = self.size();
        let (nw, nh) = (NonZeroU32::new(ww).unwrap(), NonZeroU32::new(wh).unwrap());
        self.surface
            .resize(nw, nh)
            .map_err(|e| anyhow!("window resize: {e}"))?;
        let mut buf = self
            .surface
            .buffer_mut()
            .map_err(|e| anyhow!("window buffer: {e}"))?;
        let (ww, wh) = (ww as usize, wh as usize);
        let cols: Vec<usize> = (0..ww).map(|x| (x * w / ww).min(w - 1) * 3).collect();
        for y in 0..wh {
            let row = &rgb[(y * h / wh).min(h - 1) * w * 3..];
            let out = &mut buf[y * ww..(y + 1) * ww];
            for (o, &c) in out.iter_mut().zip(&cols) {
                *o = (row[c] as u32) << 16 | (row[c + 1] as u32) << 8 | row[c + 2] as u32;
            }
        }
        buf.present().map_err(|e| anyhow!("window present: {e}"))?;
        Ok(())
    }
}
