//! The operator's keys, as a pure map from a key to what it means: `t` take off, `l` land, `e` or
//! space emergency land, `k` or Esc kill, `w` waypoint task, `c` consensus task, `q` quit (lands
//! first), `r` reset after a kill, Ctrl-C interrupt (first: land then exit; second: kill). The
//! same words are the control socket's commands.

use crate::mission::{OperatorCommand, Task};

/// A key as the terminal reports it (decoupled from crossterm so the map is testable).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// A printable character.
    Char(char),
    /// Escape.
    Esc,
    /// Ctrl + a character.
    Ctrl(char),
    /// Anything else.
    Other,
}

/// What a key asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyAction {
    /// An operator command.
    Command(OperatorCommand),
    /// Ctrl-C: first lands then exits, second kills.
    Interrupt,
}

/// The meaning of `k`, if any.
pub fn action_for(k: Key) -> Option<KeyAction> {
    use OperatorCommand as Op;
    let cmd = match k {
        Key::Char('t' | 'T') => Op::TakeOff,
        Key::Char('l' | 'L') => Op::Land,
        Key::Char('e' | 'E' | ' ') => Op::EmergencyLand,
        Key::Char('k' | 'K') | Key::Esc => Op::Kill,
        Key::Char('w' | 'W') => Op::SwitchTask(Task::Waypoint),
        Key::Char('c' | 'C') => Op::SwitchTask(Task::Consensus),
        Key::Char('q' | 'Q') => Op::Quit,
        Key::Char('r' | 'R') => Op::Reset,
        Key::Char('a' | 'A') => Op::Acknowledge,
        Key::Ctrl('c') => return Some(KeyAction::Interrupt),
        _ => return None,
    };
    Some(KeyAction::Command(cmd))
}

/// The control-socket word for a command.
pub fn word_of(cmd: OperatorCommand) -> &'static str {
    use OperatorCommand as Op;
    match cmd {
        Op::TakeOff => "takeoff",
        Op::Land => "land",
        Op::EmergencyLand => "emergency-land",
        Op::Kill => "kill",
        Op::SwitchTask(Task::Waypoint) => "waypoint",
        Op::SwitchTask(Task::Consensus) => "consensus",
        Op::Quit => "quit",
        Op::Reset => "reset",
        Op::Acknowledge => "ack",
        Op::GoTo { .. } => "goto",
        Op::LandUav { .. } => "land",
        Op::SetOffset { .. } => "formation",
    }
}

/// Parse a control-socket word (also the single-key letters).
pub fn parse_word(w: &str) -> Option<OperatorCommand> {
    use OperatorCommand as Op;
    Some(match w.trim() {
        "takeoff" | "take-off" | "t" => Op::TakeOff,
        "land" | "l" => Op::Land,
        "emergency-land" | "emergency" | "e" => Op::EmergencyLand,
        "kill" | "k" => Op::Kill,
        "waypoint" | "w" => Op::SwitchTask(Task::Waypoint),
        "consensus" | "c" => Op::SwitchTask(Task::Consensus),
        "quit" | "q" => Op::Quit,
        "reset" | "r" => Op::Reset,
        "ack" | "acknowledge" | "a" => Op::Acknowledge,
        _ => return None,
    })
}

/// Help line for the status view.
pub const KEY_HELP: &str =
    "keys: t take off  l land  e/space emergency land  k/Esc KILL  w waypoint  c consensus  q quit  r reset  a ack failsafes";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_maps_and_words_round_trip() {
        for (k, c) in [
            (Key::Char('t'), OperatorCommand::TakeOff),
            (Key::Char(' '), OperatorCommand::EmergencyLand),
            (Key::Esc, OperatorCommand::Kill),
            (Key::Char('c'), OperatorCommand::SwitchTask(Task::Consensus)),
            (Key::Char('q'), OperatorCommand::Quit),
        ] {
            assert_eq!(action_for(k), Some(KeyAction::Command(c)));
            assert_eq!(parse_word(word_of(c)), Some(c));
        }
        assert_eq!(action_for(Key::Ctrl('c')), Some(KeyAction::Interrupt));
        assert_eq!(action_for(Key::Char('x')), None);
    }
}
