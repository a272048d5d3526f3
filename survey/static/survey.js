// Progressive enhancement: with JavaScript, one button plays both clips from the start, in
// step. The page has no such button of its own, so without JavaScript nothing is shown that
// would do nothing.
(function () {
  "use strict";
  var row = document.getElementById("play-row");
  var videos = Array.prototype.slice.call(document.querySelectorAll(".pair video"));
  if (!row || videos.length !== 2) { return; }
  var button = document.createElement("button");
  button.type = "button";
  button.id = "play-both";
  button.className = "secondary";
  button.textContent = "Play both from the start";
  button.addEventListener("click", function () {
    videos.forEach(function (video) {
      video.currentTime = 0;
      var started = video.play();
      if (started && started.catch) { started.catch(function () {}); }
    });
  });
  row.appendChild(button);
}());
