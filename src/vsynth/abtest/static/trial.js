// The trial page of a viewing test (A/B pair, MOS stimulus, intelligibility stimulus). It reports
// each start and end of playback to the server (POST /api/played), which takes a vote only once
// the trial has been played through on its own clock; the answers open when the server agrees.
(function () {
  "use strict";
  const pair = document.getElementById("pair");
  const mode = pair.dataset.mode;
  const position = Number(pair.dataset.position);
  const requirePlay = pair.dataset.requirePlay === "true";
  const replay = pair.dataset.replay === "true";
  const csrf = document.querySelector('meta[name="csrf"]').content;
  const L = document.getElementById("left"), R = document.getElementById("right");
  const videos = R ? [L, R] : [L];
  const play = document.getElementById("play"), error = document.getElementById("error");
  const hint = document.getElementById("hint");
  const votes = Array.from(document.querySelectorAll(".vote"));
  let ended = 0, ready = 0, sending = false, played = false, failed = false;
  if (R) R.muted = true;  // the same original audio plays from the left video

  function post(path, body) {
    return fetch(path, {method: "POST", credentials: "same-origin",
                        headers: {"Content-Type": "application/json", "X-CSRF-Token": csrf},
                        body: JSON.stringify(Object.assign({position: position}, body))})
      .then(r => r.json().catch(() => ({})).then(j => [r, j]));
  }
  function openAnswers() {
    votes.forEach(b => { if (!b.closest("[hidden]")) b.disabled = false; });
    hint.textContent = "";
  }
  function unavailable() {
    if (failed) return;
    failed = true;
    play.disabled = true; play.textContent = "Unavailable";
    error.textContent = "Trial " + pair.dataset.number + " (sentence " + pair.dataset.utt + ") cannot be played: " +
      "a video could not be loaded. Reload the page; if it stays, tell the organiser.";
  }
  function onReady() {
    if (++ready === videos.length && !failed) {
      play.disabled = false; play.textContent = "Play";
      if (!requirePlay) openAnswers();
    }
  }
  videos.forEach(v => {
    v.addEventListener("error", unavailable);
    if (v.error) unavailable();  // failed before this script ran (networkState 3 is also a load in progress)
    else if (v.readyState >= 3) onReady();
    else v.addEventListener("canplaythrough", onReady, {once: true});
    v.addEventListener("ended", () => {
      if (++ended < videos.length) return;
      post("/api/played", {event: "end"}).then(([r, j]) => {
        if (r.ok && j.played_through) { played = true; openAnswers(); }
        else if (!r.ok) error.textContent = j.error || ("error " + r.status);
        if (replay || !played) { play.disabled = false; play.textContent = replay ? "Play again" : "Play"; }
        else { play.textContent = "Played"; }
      }).catch(e => { error.textContent = "Could not reach the server (" + e + "); try again."; play.disabled = false; });
    });
  });
  // A/B: keep the right video (muted) on the left one's clock, the audio's: its rate follows the
  // offset, and a large offset (a stall) is closed by a seek
  window.vsynthSync = {samples: 0, maxDrift: 0};  // the offsets seen while both play (for tests)
  if (R) setInterval(() => {
    if (L.paused || R.paused || R.ended) return;
    const d = L.currentTime - R.currentTime;
    window.vsynthSync.samples += 1;
    window.vsynthSync.maxDrift = Math.max(window.vsynthSync.maxDrift, Math.abs(d));
    if (Math.abs(d) > 0.25) { R.currentTime = L.currentTime; R.playbackRate = 1; }
    else R.playbackRate = Math.min(1.1, Math.max(0.9, 1 + 3 * d));
  }, 40);
  play.addEventListener("click", () => {
    ended = 0; play.disabled = true; play.textContent = "Playing...";
    post("/api/played", {event: "start"}).then(([r, j]) => {
      if (!r.ok) { error.textContent = j.error || ("error " + r.status); play.disabled = false; play.textContent = "Play"; return; }
      videos.forEach(v => { v.pause(); v.currentTime = 0; v.playbackRate = 1; });
      Promise.all(videos.map(v => v.play())).catch(e => { error.textContent = "Playback failed: " + e; play.disabled = false; });
    }).catch(e => { error.textContent = "Could not reach the server (" + e + "); try again."; play.disabled = false; });
  });
  function send(body) {
    if (sending) return;
    sending = true; votes.forEach(x => x.disabled = true);
    post("/api/vote", body).then(([r, j]) => {
      if (r.ok || r.status === 409 && /has a vote already/.test(j.error || "")) { window.location.href = "/trial"; return; }
      error.textContent = j.error || ("error " + r.status); sending = false; openAnswers();
    }).catch(e => { error.textContent = "Could not send the answer (" + e + "); try again."; sending = false; openAnswers(); });
  }
  if (mode === "ab") votes.forEach(b => b.addEventListener("click", () => send({choice: b.dataset.choice})));
  if (mode === "mos") votes.forEach(b => b.addEventListener("click", () => send({rating: Number(b.dataset.rating)})));
  if (mode === "intelligibility") {
    let letter = null;
    document.querySelectorAll(".letter").forEach(b => b.addEventListener("click", () => {
      letter = b.dataset.letter;
      document.getElementById("ask-letter").hidden = true;
      document.getElementById("ask-digit").hidden = false;
      openAnswers();
    }));
    document.querySelectorAll(".digit").forEach(b => b.addEventListener("click", () => send({letter: letter, digit: b.dataset.digit})));
  }
})();
