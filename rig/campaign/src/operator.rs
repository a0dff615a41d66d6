//! Operator steps: a protocol may ask the person at the bench to do
//! something (hold the robot up, set the slope) and to answer (did it
//! climb, hold or slide?). A [`Person`] puts each step to every [`Desk`]
//! that can reach someone (the terminal, the daemon's web console) and
//! takes the first valid answer; the trial journals what was asked, the
//! answer, where it came from and when. On the emulated station the twin
//! plays the operator's part unless the station asks for a person.
//!
//! Waiting for a person happens on a blocking thread: in virtual time that
//! stops the clock (tokio does not advance a paused clock while a blocking
//! task runs), so the twin stands still while someone reads the prompt,
//! and the timeout is on the wall clock, where the person is.

use crate::record::OperatorAnswered;
use crate::store::utc_iso;
use serde::Serialize;
use std::io::{BufRead, Write};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// The one answer an instruction takes.
pub const DONE: &str = "done";

/// One step put to the operator.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Prompt {
    /// Its number, unique in this process.
    pub id: u64,
    /// `instruct` (do this, then say done) or `ask` (pick an answer).
    pub kind: &'static str,
    /// What the operator reads.
    pub text: String,
    /// The answers it takes.
    pub choices: Vec<String>,
    /// Seconds it waits for an answer.
    pub timeout_s: f64,
    /// When it stops waiting, milliseconds since the Unix epoch (a page
    /// opened mid-prompt counts down from this, not from its own start).
    pub deadline_unix_ms: u64,
    /// What happens when no answer comes in time.
    pub on_timeout: String,
    /// What the twin did, when a person rehearses on the emulated station.
    pub hint: Option<String>,
    /// When it was put (UTC).
    pub asked_utc: String,
}

/// An answer from one desk.
#[derive(Debug, Clone, PartialEq)]
pub struct Answer {
    /// One of the prompt's choices.
    pub choice: String,
    /// Where it came from.
    pub source: String,
}

/// How a prompt ended, as its desks are told.
#[derive(Debug, Clone, PartialEq)]
pub enum Closed {
    /// Answered (perhaps at another desk).
    Answered(Answer),
    /// No answer came in time.
    TimedOut,
    /// The trial stopped asking (a cancelled run).
    Withdrawn,
}

/// Somewhere a prompt can be shown and answered.
pub trait Desk: Send + Sync + std::fmt::Debug {
    /// Show `prompt`; a valid answer goes to `reply` (once).
    fn post(&self, prompt: &Prompt, reply: Sender<Answer>);
    /// The prompt is over: stop showing it and drop its `reply`.
    fn close(&self, prompt: u64, how: &Closed);
}

/// The next prompt's number. Numbers start from the wall clock (in
/// microseconds) so that a restarted process never reuses one a page or a
/// script still holds: a stale answer can only be refused, never taken for
/// a new prompt's.
fn next_prompt_id() -> u64 {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    static START: OnceLock<()> = OnceLock::new();
    START.get_or_init(|| {
        let now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(1, |d| d.as_micros() as u64);
        // Below 2^53, so a page's JavaScript number holds it exactly.
        NEXT.store(now % (1 << 53), Ordering::Relaxed);
    });
    NEXT.fetch_add(1, Ordering::Relaxed)
}

/// Tells every desk a prompt is over and keeps its record for the journal,
/// even when the trial waiting on it is dropped (a cancel): no desk keeps
/// showing a question nobody waits for, and a withdrawn prompt is journaled
/// as one with no answer.
struct Closer<'a> {
    desks: &'a [Arc<dyn Desk>],
    answers: &'a mut Vec<OperatorAnswered>,
    record: OperatorAnswered,
    id: u64,
    how: Closed,
}

impl Drop for Closer<'_> {
    fn drop(&mut self) {
        for desk in self.desks {
            desk.close(self.id, &self.how);
        }
        let mut record = self.record.clone();
        match &self.how {
            Closed::Answered(a) => {
                record.answer = Some(a.choice.clone());
                record.source = Some(a.source.clone());
            }
            Closed::TimedOut => record.source = Some("none: timed out".into()),
            Closed::Withdrawn => record.source = Some("none: withdrawn (the run stopped)".into()),
        }
        record.closed_utc = utc_iso(SystemTime::now());
        self.answers.push(record);
    }
}

/// The person at the bench, reached through `desks`.
#[derive(Debug)]
pub struct Person {
    desks: Vec<Arc<dyn Desk>>,
    timeout: Duration,
    answers: Vec<OperatorAnswered>,
}

impl Person {
    /// A person reached through `desks`, who has `timeout` for each step.
    pub fn new(desks: Vec<Arc<dyn Desk>>, timeout: Duration) -> Self {
        Person {
            desks,
            timeout,
            answers: Vec::new(),
        }
    }

    /// Ask for `action` and wait until it is done.
    pub async fn instruct(&mut self, action: &str) -> std::io::Result<()> {
        self.put("instruct", action, &[DONE], None)
            .await
            .map(|_| ())
    }

    /// Ask `question`; the answer is one of `choices`. `hint` is what the
    /// twin did, shown when a person rehearses on the emulated station.
    pub async fn ask(
        &mut self,
        question: &str,
        choices: &[&str],
        hint: Option<String>,
    ) -> std::io::Result<String> {
        self.put("ask", question, choices, hint).await
    }

    /// Every prompt since the last call, answered or not, for the journal
    /// (protocol, trial and attempt are the caller's to fill in).
    pub fn take_answers(&mut self) -> Vec<OperatorAnswered> {
        std::mem::take(&mut self.answers)
    }

    async fn put(
        &mut self,
        kind: &'static str,
        text: &str,
        choices: &[&str],
        hint: Option<String>,
    ) -> std::io::Result<String> {
        let timeout = self.timeout;
        let now = SystemTime::now();
        let prompt = Prompt {
            id: next_prompt_id(),
            kind,
            text: text.to_string(),
            choices: choices.iter().map(|c| c.to_string()).collect(),
            timeout_s: timeout.as_secs_f64(),
            deadline_unix_ms: (now + timeout)
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_millis() as u64),
            on_timeout: format!(
                "with no answer in {}, the robot is stopped and the run stops here; its data so far is kept, and rig run --resume on its run folder goes on from this trial",
                human(timeout)
            ),
            hint,
            asked_utc: utc_iso(now),
        };
        if self.desks.is_empty() {
            return Err(std::io::Error::other(
                "nobody can be asked: this station needs a person, and no terminal or console is attached",
            ));
        }
        let (reply, answers) = mpsc::channel::<Answer>();
        for desk in &self.desks {
            desk.post(&prompt, reply.clone());
        }
        drop(reply);
        let mut closer = Closer {
            desks: &self.desks,
            answers: &mut self.answers,
            record: OperatorAnswered {
                protocol: String::new(),
                trial: 0,
                attempt: 0,
                prompt: prompt.text.clone(),
                choices: prompt.choices.clone(),
                answer: None,
                source: None,
                asked_utc: prompt.asked_utc.clone(),
                closed_utc: String::new(),
            },
            id: prompt.id,
            how: Closed::Withdrawn,
        };
        let allowed = prompt.choices.clone();
        let waited = tokio::task::spawn_blocking(move || {
            let deadline = Instant::now() + timeout;
            loop {
                let left = deadline.saturating_duration_since(Instant::now());
                match answers.recv_timeout(left) {
                    Ok(a) if allowed.contains(&a.choice) => return Ok(a),
                    Ok(_) => continue,
                    // An answer sent at the very deadline still counts,
                    // since its desk told its sender it was taken.
                    Err(RecvTimeoutError::Timeout) => {
                        return answers
                            .try_recv()
                            .ok()
                            .filter(|a| allowed.contains(&a.choice))
                            .ok_or(RecvTimeoutError::Timeout);
                    }
                    Err(e) => return Err(e),
                }
            }
        })
        .await
        .map_err(|e| std::io::Error::other(format!("waiting for the operator: {e}")))?;
        match waited {
            Ok(answer) => {
                closer.how = Closed::Answered(answer.clone());
                Ok(answer.choice)
            }
            Err(RecvTimeoutError::Timeout) => {
                closer.how = Closed::TimedOut;
                Err(std::io::Error::new(
                    std::io::ErrorKind::TimedOut,
                    format!("no answer in {} to {:?}", human(timeout), prompt.text),
                ))
            }
            Err(RecvTimeoutError::Disconnected) => Err(std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                "every place the operator could answer has closed (an operator-driven station needs a terminal or the daemon's console)",
            )),
        }
    }
}

/// A duration as a person says it.
fn human(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s >= 120.0 && s % 60.0 == 0.0 {
        format!("{} min", s / 60.0)
    } else {
        format!("{s} s")
    }
}

/// `line` as one of `choices`: the whole word or its first letter, any case.
pub fn match_choice<'a>(line: &str, choices: &'a [String]) -> Option<&'a str> {
    let answer = line.trim().to_ascii_lowercase();
    if choices.len() == 1 && choices[0] == DONE {
        return Some(DONE);
    }
    choices
        .iter()
        .find(|c| **c == answer || (answer.chars().count() == 1 && c.starts_with(answer.as_str())))
        .map(String::as_str)
}

/// The terminal: prompts on standard error, answers on standard input, the
/// oldest open prompt first. One reader of standard input for the process.
#[derive(Debug, Default)]
pub struct Terminal {
    open: Mutex<TerminalState>,
}

#[derive(Debug, Default)]
struct TerminalState {
    prompts: Vec<(Prompt, Sender<Answer>)>,
    reading: bool,
    closed: bool,
}

impl Terminal {
    /// The process's terminal.
    pub fn shared() -> Arc<Terminal> {
        static TERMINAL: OnceLock<Arc<Terminal>> = OnceLock::new();
        TERMINAL.get_or_init(Arc::default).clone()
    }

    fn show(prompt: &Prompt) {
        let mut err = std::io::stderr();
        if let Some(hint) = &prompt.hint {
            let _ = writeln!(err, "\n   ({hint})");
        }
        let _ = if prompt.kind == "instruct" {
            writeln!(err, "\n>> {}\n   press Enter when done", prompt.text)
        } else {
            writeln!(err, "\n>> {} [{}]", prompt.text, prompt.choices.join("/"))
        };
        let _ = writeln!(err, "   ({})", prompt.on_timeout);
    }

    fn read(self: Arc<Self>) {
        let stdin = std::io::stdin();
        let mut line = String::new();
        loop {
            line.clear();
            let got = stdin.lock().read_line(&mut line);
            let mut open = self.open.lock().expect("terminal lock");
            if !matches!(got, Ok(n) if n > 0) {
                // Standard input closed: whoever waits on the terminal
                // alone learns that nobody is there.
                open.closed = true;
                open.prompts.clear();
                return;
            }
            let Some((prompt, reply)) = open.prompts.first() else {
                continue;
            };
            match match_choice(&line, &prompt.choices) {
                Some(choice) => {
                    let _ = reply.send(Answer {
                        choice: choice.to_string(),
                        source: "terminal".into(),
                    });
                    open.prompts.remove(0);
                }
                None => {
                    let _ = writeln!(
                        std::io::stderr(),
                        "   {:?} is not an answer: type one of {}",
                        line.trim(),
                        prompt.choices.join(", ")
                    );
                }
            }
        }
    }
}

impl Desk for Arc<Terminal> {
    fn post(&self, prompt: &Prompt, reply: Sender<Answer>) {
        let mut open = self.open.lock().expect("terminal lock");
        if open.closed {
            return;
        }
        Terminal::show(prompt);
        open.prompts.push((prompt.clone(), reply));
        if !open.reading {
            open.reading = true;
            let me = self.clone();
            std::thread::spawn(move || me.read());
        }
    }

    fn close(&self, prompt: u64, how: &Closed) {
        let mut open = self.open.lock().expect("terminal lock");
        let before = open.prompts.len();
        open.prompts.retain(|(p, _)| p.id != prompt);
        if open.prompts.len() < before
            && let Closed::Answered(a) = how
        {
            let _ = writeln!(
                std::io::stderr(),
                "   answered from the {}: {}",
                a.source,
                a.choice
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A desk that answers every prompt with a fixed choice, and remembers
    /// what it was told.
    #[derive(Debug, Default)]
    struct Scripted {
        answer: Option<String>,
        closed: Mutex<Vec<(u64, Closed)>>,
        posted: Mutex<Vec<Prompt>>,
        /// Replies kept until the prompt closes, as a real desk keeps them.
        held: Mutex<Vec<Sender<Answer>>>,
    }

    impl Desk for Scripted {
        fn post(&self, prompt: &Prompt, reply: Sender<Answer>) {
            self.posted.lock().unwrap().push(prompt.clone());
            if let Some(a) = &self.answer {
                let _ = reply.send(Answer {
                    choice: a.clone(),
                    source: "script".into(),
                });
            }
            self.held.lock().unwrap().push(reply);
        }
        fn close(&self, prompt: u64, how: &Closed) {
            self.held.lock().unwrap().clear();
            self.closed.lock().unwrap().push((prompt, how.clone()));
        }
    }

    fn rt() -> tokio::runtime::Runtime {
        tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .start_paused(true)
            .build()
            .unwrap()
    }

    #[test]
    fn the_first_valid_answer_wins_and_every_desk_hears_of_it() {
        let wrong = Arc::new(Scripted {
            answer: Some("maybe".into()),
            ..Default::default()
        });
        let right = Arc::new(Scripted {
            answer: Some("held".into()),
            ..Default::default()
        });
        let desks: Vec<Arc<dyn Desk>> = vec![wrong.clone(), right.clone()];
        let mut person = Person::new(desks, Duration::from_secs(5));
        let got = rt()
            .block_on(person.ask("Did it climb?", &["climbed", "held", "slid"], None))
            .unwrap();
        assert_eq!(got, "held");
        let log = person.take_answers();
        assert_eq!(log.len(), 1);
        assert_eq!(log[0].answer.as_deref(), Some("held"));
        assert_eq!(log[0].source.as_deref(), Some("script"));
        for desk in [&wrong, &right] {
            let closed = desk.closed.lock().unwrap();
            assert!(matches!(&closed[..], [(_, Closed::Answered(a))] if a.choice == "held"));
        }
        let shown = &right.posted.lock().unwrap()[0];
        assert!(shown.on_timeout.contains("robot is stopped"), "{shown:?}");
    }

    /// Paused virtual time does not run out while a person is asked: the
    /// timeout is on the wall clock, and the twin's clock stands still.
    #[test]
    fn no_answer_times_out_on_the_wall_clock_and_the_virtual_clock_stands_still() {
        let silent = Arc::new(Scripted::default());
        let mut person = Person::new(vec![silent.clone()], Duration::from_millis(300));
        let wall = Instant::now();
        let (result, virtual_elapsed) = rt().block_on(async {
            let start = tokio::time::Instant::now();
            let r = person.instruct("Hold the robot up").await;
            (r, start.elapsed())
        });
        let err = result.unwrap_err();
        assert_eq!(err.kind(), std::io::ErrorKind::TimedOut, "{err}");
        assert!(wall.elapsed() >= Duration::from_millis(300));
        assert_eq!(virtual_elapsed, Duration::ZERO);
        assert!(matches!(
            &silent.closed.lock().unwrap()[..],
            [(_, Closed::TimedOut)]
        ));
        let log = person.take_answers();
        assert_eq!(log[0].answer, None);
        assert_eq!(log[0].choices, vec![DONE.to_string()]);
    }

    #[test]
    fn a_prompt_dropped_mid_wait_is_withdrawn_at_every_desk_and_journaled_unanswered() {
        let silent = Arc::new(Scripted::default());
        let mut person = Person::new(vec![silent.clone()], Duration::from_secs(30));
        rt().block_on(async {
            // The run is cancelled while the person reads the prompt.
            let asked = person.instruct("Hold the robot up");
            tokio::select! {
                biased;
                _ = asked => panic!("nobody answered"),
                _ = tokio::task::yield_now() => {}
            }
        });
        assert!(matches!(
            &silent.closed.lock().unwrap()[..],
            [(_, Closed::Withdrawn)]
        ));
        assert!(
            silent.held.lock().unwrap().is_empty(),
            "its reply is dropped"
        );
        let log = person.take_answers();
        assert_eq!(log.len(), 1);
        assert_eq!(log[0].answer, None);
        assert!(log[0].source.as_deref().unwrap().contains("withdrawn"));
    }

    #[test]
    fn prompt_numbers_never_repeat_and_fit_a_javascript_number() {
        let a = next_prompt_id();
        let b = next_prompt_id();
        assert!(b > a && b < (1 << 53));
    }

    #[test]
    fn a_person_with_no_desk_is_an_error_not_a_hang() {
        let mut person = Person::new(Vec::new(), Duration::from_secs(1));
        assert!(rt().block_on(person.instruct("x")).is_err());
    }

    #[test]
    fn a_typed_answer_is_the_word_or_its_first_letter() {
        let choices: Vec<String> = ["climbed", "held", "slid"].map(String::from).into();
        assert_eq!(match_choice(" H\n", &choices), Some("held"));
        assert_eq!(match_choice("slid", &choices), Some("slid"));
        assert_eq!(match_choice("x", &choices), None);
        assert_eq!(match_choice("", &choices), None);
        assert_eq!(match_choice("", &[DONE.to_string()]), Some(DONE));
    }
}
