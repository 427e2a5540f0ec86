// The datasets table (research and datasets pages): every version with how it was drawn, and Export buttons for
// LeRobot v3.0 (a zip of its folder) or robomimic HDF5. An export is a job a worker writes into the artifact
// store; the button shows its progress, then hands the browser its signed link (a plain link sends no token),
// which the browser streams to disk, and which a broken download resumes from.
import { $, api, row } from "./api.js";

const FORMATS = { lerobot: "LeRobot v3.0", robomimic: "robomimic" };
const POLL_MS = 500;

async function download(dataset, format, split, status) {
  const exports = `/datasets/${encodeURIComponent(dataset.name)}/exports`;
  let job = await api(exports, { method: "POST", body: JSON.stringify({ format, split, version: dataset.version }) });
  while (job.status === "queued" || job.status === "running") {
    status.textContent = job.status === "queued" ? "queued" : `exporting ${Math.round(job.progress * 100)}%`;
    await new Promise((resolve) => setTimeout(resolve, POLL_MS));
    job = await api(`${exports}/${job.id}`);
  }
  if (job.status !== "done") {
    status.textContent = `failed: ${job.error || job.status}`;
    return;
  }
  const link = Object.assign(document.createElement("a"),
    { href: job.download, download: job.file_name, textContent: `download ${job.file_name}` });
  status.replaceChildren(link);
  link.click();
}

function exportCell(dataset) {
  const td = document.createElement("td");
  const split = document.createElement("select");
  split.className = "export-split";
  split.append(...["all", "train", "heldout"].map((s) => new Option(s, s)));
  const status = Object.assign(document.createElement("span"), { className: "export-status" });
  td.append(split);
  for (const [format, label] of Object.entries(FORMATS)) {
    const button = Object.assign(document.createElement("button"), { textContent: label });
    button.dataset.format = format;
    button.onclick = async () => {
      button.disabled = true;
      try {
        await download(dataset, format, split.value, status);
      } catch (error) {
        status.textContent = `failed: ${error.message}`;
      } finally {
        button.disabled = false;
      }
    };
    td.append(" ", button);
  }
  td.append(" ", status);
  return td;
}

// The datasets table (with Export buttons and a link to each one's episodes); returns the list.
export async function showDatasets() {
  const datasets = await api("/datasets");
  $("dataset-rows").replaceChildren(...datasets.map((d) => {
    const mix = Object.entries(d.mix).map(([p, s]) => `${p}=${s}`).join(", ");
    const share = d.success_share === null ? "" : `, ${Math.round(100 * d.success_share)}% success`;
    const tr = row([d.name, d.version, mix, `${d.train_steps} / ${d.train_episodes}`,
      `${d.heldout_steps} / ${d.heldout_episodes}`, `${d.label_source}${share}`]);
    tr.dataset.dataset = `${d.name} v${d.version}`;
    tr.append(exportCell(d));
    const episodes = Object.assign(document.createElement("a"), {
      href: `/episodes.html?dataset=${encodeURIComponent(d.name)}`, textContent: "episodes" });
    tr.lastChild.append(" ", episodes);
    return tr;
  }));
  return datasets;
}
