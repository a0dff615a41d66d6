//! Operator steps: a protocol may ask the person at the bench to do
//! something (place the robot, set the slope, hold it in the air) and to
//! answer (climbed / held / slid). On a real station the console asks; on
//! the emulated station the twin plays the operator's part.

use std::future::Future;
use std::io::Write;
use tokio::io::{AsyncBufReadExt, BufReader};

/// Someone who can act on the bench and answer questions.
pub trait Operator: Send {
    /// Ask for `action` and wait until it is done.
    fn instruct(&mut self, action: &str) -> impl Future<Output = std::io::Result<()>> + Send;
    /// Ask `question`; the answer is one of `choices` (the operator is asked
    /// again until it is).
    fn ask(
        &mut self,
        question: &str,
        choices: &[&str],
    ) -> impl Future<Output = std::io::Result<String>> + Send;
}

/// The person at the terminal: prompts on standard error, answers on
/// standard input.
pub struct Console {
    input: BufReader<tokio::io::Stdin>,
}

impl Default for Console {
    fn default() -> Self {
        Console {
            input: BufReader::new(tokio::io::stdin()),
        }
    }
}

impl Console {
    async fn line(&mut self) -> std::io::Result<String> {
        let mut line = String::new();
        if self.input.read_line(&mut line).await? == 0 {
            return Err(std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                "the operator's input closed (an operator-driven station needs a terminal)",
            ));
        }
        Ok(line.trim().to_string())
    }
}

impl Operator for Console {
    async fn instruct(&mut self, action: &str) -> std::io::Result<()> {
        // A prompt nobody can see is an error the trial reports (and the
        // robot is stopped), never a panic.
        writeln!(std::io::stderr(), "\n>> {action}\n   press Enter when done")?;
        self.line().await.map(|_| ())
    }

    async fn ask(&mut self, question: &str, choices: &[&str]) -> std::io::Result<String> {
        loop {
            writeln!(std::io::stderr(), "\n>> {question} [{}]", choices.join("/"))?;
            let answer = self.line().await?.to_ascii_lowercase();
            if let Some(c) = choices
                .iter()
                .find(|c| **c == answer || (answer.len() == 1 && c.starts_with(&answer)))
            {
                return Ok((*c).to_string());
            }
            writeln!(
                std::io::stderr(),
                "   {answer:?} is not an answer: type one of {}",
                choices.join(", ")
            )?;
        }
    }
}
