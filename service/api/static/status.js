// A design page's live status: the API's server-sent events update the progress bar and
// the counts; once every run has finished the page reloads to show the results.
const status = document.getElementById("status");
if (status && status.dataset.finished !== "1") {
  const source = new EventSource(status.dataset.events);
  source.addEventListener("status", (event) => {
    const design = JSON.parse(event.data);
    document.getElementById("progress").value = design.progress;
    document.getElementById("counts").textContent = Object.entries(design.counts)
      .sort().map(([state, n]) => `${state}: ${n}`).join(", ");
    if (design.finished_fraction >= 1) {
      source.close();
      window.location.reload();
    }
  });
}
