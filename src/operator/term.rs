//! The terminal: the only module that touches it (crossterm). Raw mode and the alternate screen
//! are entered on start and restored when the terminal thread ends and from a panic hook, so a
//! crash never leaves the operator's shell in raw mode. The thread redraws the status view at
//! 10 Hz and turns keys into commands (see [`super::keys`]). Works over SSH and inside tmux (plain
//! ANSI sequences, no mouse).

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use crossterm::{cursor, queue, style, terminal};

use super::interrupt::Interrupts;
use super::keys::{action_for, Key, KeyAction, KEY_HELP};
use super::view::render_screen;
use super::OperatorError;
use crate::runtime::OperatorPort;

/// Redraw period (10 Hz).
const REDRAW: Duration = Duration::from_millis(100);

static RAW: AtomicBool = AtomicBool::new(false);

fn restore() {
    if RAW.swap(false, Ordering::SeqCst) {
        let mut out = std::io::stdout();
        let _ = crossterm::execute!(out, terminal::LeaveAlternateScreen, cursor::Show);
        let _ = terminal::disable_raw_mode();
    }
}

fn key_of(code: KeyCode, mods: KeyModifiers) -> Key {
    match code {
        KeyCode::Char(c) if mods.contains(KeyModifiers::CONTROL) => Key::Ctrl(c),
        KeyCode::Char(c) => Key::Char(c),
        KeyCode::Esc => Key::Esc,
        _ => Key::Other,
    }
}

fn draw(out: &mut impl Write, lines: &[String]) -> std::io::Result<()> {
    queue!(out, cursor::MoveTo(0, 0))?;
    let n = lines.len();
    for (k, l) in lines.iter().enumerate() {
        queue!(
            out,
            style::Print(l),
            terminal::Clear(terminal::ClearType::UntilNewLine)
        )?;
        if k + 1 < n {
            queue!(out, style::Print("\r\n"))?;
        }
    }
    queue!(out, terminal::Clear(terminal::ClearType::FromCursorDown))?;
    out.flush()
}

/// Enter raw mode and start the terminal thread; it ends when the daemon stops.
pub fn start(
    shared: Arc<OperatorPort>,
    ints: Arc<Interrupts>,
) -> Result<JoinHandle<()>, OperatorError> {
    terminal::enable_raw_mode().map_err(OperatorError::Terminal)?;
    RAW.store(true, Ordering::SeqCst);
    let prev = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        restore();
        prev(info);
    }));
    let mut out = std::io::stdout();
    if let Err(e) = crossterm::execute!(out, terminal::EnterAlternateScreen, cursor::Hide) {
        restore();
        return Err(OperatorError::Terminal(e));
    }
    std::thread::Builder::new()
        .name("flockd-term".into())
        .spawn(move || {
            let mut out = std::io::stdout();
            let mut last_key = String::from("last key: none yet");
            let mut next_draw = Instant::now();
            while !shared.stopping() {
                let now = Instant::now();
                if now >= next_draw {
                    // The layout follows the terminal's size at every redraw (80 columns and up).
                    let (w, h) = terminal::size().unwrap_or((80, 24));
                    let screen = render_screen(
                        &shared.status(),
                        usize::from(w),
                        usize::from(h),
                        KEY_HELP,
                        &last_key,
                    );
                    let _ = draw(&mut out, &screen);
                    next_draw = now + REDRAW;
                }
                let wait = next_draw.saturating_duration_since(Instant::now());
                match event::poll(wait) {
                    Ok(true) => {
                        if let Ok(Event::Key(k)) = event::read() {
                            if k.kind == KeyEventKind::Release {
                                continue;
                            }
                            match action_for(key_of(k.code, k.modifiers)) {
                                Some(KeyAction::Command(c)) => {
                                    shared.command(c);
                                    last_key =
                                        format!("last key: sent {}", super::keys::word_of(c));
                                    tracing::info!(command = super::keys::word_of(c), "key");
                                }
                                Some(KeyAction::Interrupt) => {
                                    last_key = format!("last key: {}", ints.interrupt(&shared));
                                }
                                None => {}
                            }
                            next_draw = Instant::now();
                        }
                    }
                    Ok(false) => {}
                    Err(_) => std::thread::sleep(REDRAW),
                }
            }
            restore();
        })
        .map_err(|e| {
            restore();
            OperatorError::Terminal(e)
        })
}

/// Restore the terminal now (idempotent; also done by the thread and the panic hook).
pub fn restore_terminal() {
    restore();
}
